#include "daemon/bundle/compression.h"

#include <lz4frame.h>
#include <zstd.h>

#include "absl/strings/str_cat.h"

namespace duet::mcap {

absl::StatusOr<Compression> ParseCompression(std::string_view name) {
  if (name == "none") return Compression::kNone;
  if (name == "zstd") return Compression::kZstd;
  if (name == "lz4") return Compression::kLz4;
  return absl::InvalidArgumentError(absl::StrCat("compression '", std::string(name), "' (use none, zstd or lz4)"));
}

const char* CompressionRecordName(Compression c) {
  switch (c) {
    case Compression::kNone: return "";
    case Compression::kZstd: return "zstd";
    case Compression::kLz4: return "lz4";
  }
  return "";
}

const char* CompressionConfigName(Compression c) {
  return c == Compression::kNone ? "none" : CompressionRecordName(c);
}

struct Compressor::State {
  ZSTD_CCtx* zstd = nullptr;
  ~State() { ZSTD_freeCCtx(zstd); }
};

Compressor::Compressor(Compression codec, int zstd_level)
    : codec_(codec), zstd_level_(zstd_level), state_(std::make_unique<State>()) {}

Compressor::~Compressor() = default;

absl::Status Compressor::Compress(std::string_view in, std::string* out) {
  if (codec_ == Compression::kZstd) {
    if (state_->zstd == nullptr) state_->zstd = ZSTD_createCCtx();
    if (state_->zstd == nullptr) return absl::ResourceExhaustedError("zstd: no compression context");
    out->resize(ZSTD_compressBound(in.size()));
    const size_t n = ZSTD_compressCCtx(state_->zstd, out->data(), out->size(), in.data(), in.size(), zstd_level_);
    if (ZSTD_isError(n)) return absl::InternalError(absl::StrCat("zstd: ", ZSTD_getErrorName(n)));
    out->resize(n);
    return absl::OkStatus();
  }
  if (codec_ == Compression::kLz4) {
    LZ4F_preferences_t prefs{};
    prefs.frameInfo.contentSize = in.size();  // lets readers size their buffer
    out->resize(LZ4F_compressFrameBound(in.size(), &prefs));
    const size_t n = LZ4F_compressFrame(out->data(), out->size(), in.data(), in.size(), &prefs);
    if (LZ4F_isError(n)) return absl::InternalError(absl::StrCat("lz4: ", LZ4F_getErrorName(n)));
    out->resize(n);
    return absl::OkStatus();
  }
  out->assign(in);
  return absl::OkStatus();
}

absl::Status Decompress(std::string_view record_name, std::string_view in, size_t uncompressed_size,
                        std::string* out) {
  // The record's size is read from the file: check it before allocating it (found by the MCAP
  // fuzzer: a chunk claiming exabytes).
  constexpr size_t kMaxChunkBytes = size_t{256} << 20;
  if (uncompressed_size > kMaxChunkBytes) {
    return absl::DataLossError(absl::StrCat("a chunk of ", uncompressed_size, " bytes uncompressed, more than the ",
                                            kMaxChunkBytes, " any reader here takes"));
  }
  if (record_name == "zstd") {
    const unsigned long long framed = ZSTD_getFrameContentSize(in.data(), in.size());
    if (framed == ZSTD_CONTENTSIZE_ERROR) return absl::DataLossError("zstd chunk: not a zstd frame");
    if (framed != ZSTD_CONTENTSIZE_UNKNOWN && framed != uncompressed_size) {
      return absl::DataLossError(absl::StrCat("zstd chunk holds ", framed, " bytes, its record says ", uncompressed_size));
    }
  }
  out->resize(uncompressed_size);
  if (record_name == "zstd") {
    const size_t n = ZSTD_decompress(out->data(), out->size(), in.data(), in.size());
    if (ZSTD_isError(n)) return absl::DataLossError(absl::StrCat("zstd chunk: ", ZSTD_getErrorName(n)));
    if (n != uncompressed_size) {
      return absl::DataLossError(absl::StrCat("zstd chunk holds ", n, " bytes, its record says ", uncompressed_size));
    }
    return absl::OkStatus();
  }
  if (record_name == "lz4") {
    LZ4F_dctx* dctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&dctx, LZ4F_VERSION))) {
      return absl::ResourceExhaustedError("lz4: no decompression context");
    }
    size_t in_pos = 0, out_pos = 0;
    size_t hint = 1;
    while (hint != 0 && in_pos < in.size()) {
      size_t src = in.size() - in_pos, dst = out->size() - out_pos;
      hint = LZ4F_decompress(dctx, out->data() + out_pos, &dst, in.data() + in_pos, &src, nullptr);
      if (LZ4F_isError(hint)) {
        LZ4F_freeDecompressionContext(dctx);
        return absl::DataLossError(absl::StrCat("lz4 chunk: ", LZ4F_getErrorName(hint)));
      }
      in_pos += src;
      out_pos += dst;
      if (src == 0 && dst == 0) break;  // no progress: truncated or oversized content
    }
    LZ4F_freeDecompressionContext(dctx);
    if (hint != 0 || out_pos != uncompressed_size) {
      return absl::DataLossError(absl::StrCat("lz4 chunk decompresses to ", out_pos, " bytes (frame ",
                                              hint == 0 ? "complete" : "incomplete", "), its record says ",
                                              uncompressed_size));
    }
    return absl::OkStatus();
  }
  return absl::UnimplementedError(absl::StrCat("MCAP compression '", std::string(record_name), "'"));
}

}  // namespace duet::mcap
