#pragma once
// What the fuzz targets share: a scratch file for parsers that read paths, and a reader that
// cuts one input into parts.

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace duet::fuzz {

// A private folder for this process, made once and removed at exit. (The path lives on the
// heap, never freed, so the exit handler can still read it.)
inline const std::string& ScratchDir() {
  static const std::string* dir = [] {
    std::string tmpl = (std::filesystem::temp_directory_path() / "duet-fuzz.XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) std::abort();
    auto* kept = new std::string(tmpl);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(ScratchDir(), ec);
    });
    return kept;
  }();
  return *dir;
}

// Writes `bytes` to ScratchDir()/name (creating its folders) and returns the path.
inline std::string WriteScratch(const std::string& name, std::string_view bytes) {
  const std::filesystem::path p = std::filesystem::path(ScratchDir()) / name;
  std::filesystem::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return p.string();
}

// Takes an input apart from the front: bytes, little-endian integers, length-prefixed parts.
class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  size_t left() const { return n_; }
  uint8_t Byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  uint32_t U16() { return Byte() | static_cast<uint32_t>(Byte()) << 8; }
  uint32_t U24() { return U16() | static_cast<uint32_t>(Byte()) << 16; }
  std::string_view Take(size_t k) {
    k = std::min(k, n_);
    std::string_view v(reinterpret_cast<const char*>(p_), k);
    p_ += k;
    n_ -= k;
    return v;
  }
  // A part of at most 16 MiB, its length in the first three bytes.
  std::string_view Part() { return Take(U24()); }
  std::string_view Rest() { return Take(n_); }

 private:
  const uint8_t* p_;
  size_t n_;
};

}  // namespace duet::fuzz
