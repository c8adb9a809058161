#include <string>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"

namespace duet {

absl::Status ErrnoStatus(int error_number, std::string_view what) {
  return absl::ErrnoToStatus(error_number, std::string(what));
}

}  // namespace duet
