#include "duet/base/process.h"

#include <cstdio>
#include <cstring>

namespace duet {

int64_t PeakResidentBytes() {
  std::FILE* f = std::fopen("/proc/self/status", "re");
  if (f == nullptr) return -1;
  int64_t kib = -1;
  char line[256];
  while (std::fgets(line, sizeof line, f) != nullptr) {
    long long v = 0;
    if (std::strncmp(line, "VmHWM:", 6) == 0 && std::sscanf(line + 6, "%lld", &v) == 1) {
      kib = v;
      break;
    }
  }
  std::fclose(f);
  return kib < 0 ? -1 : kib * 1024;
}

}  // namespace duet
