#include "daemon/core/recovery.h"

#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/manifest.h"
#include "daemon/core/paths.h"
#include "daemon/core/take.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"

namespace duet {

namespace fs = std::filesystem;

std::vector<std::string> FindUnfinishedTakes(const std::string& root) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& day : fs::directory_iterator(root, ec)) {
    if (!day.is_directory()) continue;
    for (const auto& take : fs::directory_iterator(day.path(), ec)) {
      const fs::path manifest = take.path() / "take.json";
      if (!fs::exists(manifest)) continue;
      auto m = ReadManifest(take.path().string());
      if (!m.ok()) continue;
      auto state = TakeStateFromName(m->state);
      if (!state || !IsTerminal(*state)) out.push_back(take.path().string());
    }
  }
  return out;
}

namespace {

// The take's device logs, listed only once a take ends: each devicelog/**.mcap closed (its
// index rebuilt when the daemon died while writing it) and listed as it now is.
void RecoverDeviceLogs(const std::string& dir, TakeManifest* m, std::vector<std::string>* notes) {
  const fs::path logs = fs::path(dir) / "devicelog";
  std::error_code ec;
  if (!fs::is_directory(logs, ec)) return;
  std::vector<fs::path> files;
  for (auto it = fs::recursive_directory_iterator(logs, ec); !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it->is_regular_file() && !it->is_symlink() && it->path().extension() == ".mcap") files.push_back(it->path());
  }
  std::sort(files.begin(), files.end());
  m->device_logs.clear();
  for (const fs::path& p : files) {
    DeviceLogRecord r;
    r.file = fs::relative(p, dir).string();
    r.device_id = fs::relative(p, logs).replace_extension().string();
    auto map = MappedFile::Open(p.string());
    if (!map.ok()) continue;
    auto scan = mcap::Scan(map->view());
    if (!scan.ok()) {
      notes->push_back(absl::StrCat(r.file, ": unreadable: ", scan.status().message()));
      continue;
    }
    if (scan->has_footer) {
      r.messages = static_cast<int64_t>(scan->messages.size());
    } else {
      auto kept = mcap::RebuildMcap(p.string());
      if (!kept.ok()) {
        notes->push_back(absl::StrCat(r.file, ": rebuild failed: ", kept.status().message()));
        continue;
      }
      r.messages = static_cast<int64_t>(*kept);
      notes->push_back(absl::StrCat(r.file, ": index rebuilt, ", *kept, " records kept"));
    }
    if (auto again = MappedFile::Open(p.string()); again.ok()) {
      if (auto rescan = mcap::Scan(again->view()); rescan.ok()) {
        for (const mcap::Message& msg : rescan->messages) {
          const auto ch = rescan->channels.find(msg.channel_id);
          if (ch != rescan->channels.end()) ++r.seams[ch->second.topic.substr(1)];
          if (r.first_ns == 0) r.first_ns = static_cast<int64_t>(msg.log_time);
          r.last_ns = std::max(r.last_ns, static_cast<int64_t>(msg.log_time));
        }
      }
    }
    if (auto sha = Sha256File(p.string()); sha.ok()) r.sha256 = *sha;
    m->device_logs.push_back(std::move(r));
  }
}

}  // namespace

absl::StatusOr<std::vector<std::string>> RecoverTake(const std::string& dir) {
  DUET_ASSIGN_OR_RETURN(TakeManifest m, ReadManifest(dir));
  std::vector<std::string> notes;
  notes.push_back(absl::StrCat("daemon stopped while the take was ", m.state,
                               "; closed by recovery at ", UtcNow(), " (manifest last written ",
                               m.updated_utc, ")"));
  if (m.state == "armed") {
    m.state = "aborted";
    notes.push_back("the take had not started; nothing was recorded");
  } else {
    for (StreamRecord& s : m.streams) {
      auto file = BundleFile(dir, s.file);
      if (!file.ok()) {
        // Missing, or a name that leaves the bundle: nothing outside it is opened or repaired.
        notes.push_back(absl::StrCat(s.name, ": ", file.status().message(), ", stream lost"));
        s.count = 0;
        continue;
      }
      const std::string& path = *file;
      const int64_t listed = s.count;
      if (s.kind == "audio") {
        auto frames = RepairWavHeader(path);
        if (!frames.ok()) {
          notes.push_back(absl::StrCat(s.name, ": ", frames.status().message()));
          continue;
        }
        s.count = *frames;
      } else {
        DUET_ASSIGN_OR_RETURN(MappedFile map, MappedFile::Open(path));
        auto scan = mcap::Scan(map.view());
        if (!scan.ok()) {
          notes.push_back(absl::StrCat(s.name, ": unreadable: ", scan.status().message()));
          continue;
        }
        if (scan->has_footer) {
          s.count = static_cast<int64_t>(scan->messages.size());
        } else {
          auto kept = mcap::RebuildMcap(path);
          if (!kept.ok()) {
            notes.push_back(absl::StrCat(s.name, ": rebuild failed: ", kept.status().message()));
            continue;
          }
          s.count = static_cast<int64_t>(*kept);
          notes.push_back(absl::StrCat(s.name, ": index rebuilt, ", *kept, " frames kept; the chunk being written when the daemon died (about half a second) is lost"));
        }
      }
      notes.push_back(absl::StrCat(s.name, ": ", s.count, " ", s.kind == "audio" ? "samples" : "frames",
                                   " on disk (the last manifest listed ", listed, ")"));
      if (auto sha = BundleFileSha256(path, m.schema_version); sha.ok()) s.sha256 = *sha;
      if (s.kind == "audio") s.data_offset = WavDataOffset(path);
    }
    RecoverDeviceLogs(dir, &m, &notes);
    if (m.stop_frame < 0) notes.push_back("no stop frame had been set; streams end where their data ends; no export/ conform");
    m.state = "recovered";
  }
  m.recovered = true;
  for (const std::string& n : notes) m.recovery_notes.push_back(n);
  m.updated_utc = UtcNow();
  std::error_code ec;
  fs::remove(dir + "/.reserve", ec);
  DUET_RETURN_IF_ERROR(WriteManifest(dir, m));
  return notes;
}

}  // namespace duet
