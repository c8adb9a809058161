#include <libimobiledevice/afc.h>
#include <libimobiledevice/house_arrest.h>
#include <libimobiledevice/libimobiledevice.h>
#include <libimobiledevice/lockdown.h>
#include <plist/plist.h>

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/livelink_afc.h"

namespace duet {
namespace {

// RAII for the libimobiledevice handles, freed in reverse order of creation.
struct DeviceFree {
  void operator()(idevice_private* d) const { idevice_free(d); }
};
struct LockdownFree {
  void operator()(lockdownd_client_private* c) const { lockdownd_client_free(c); }
};
struct HouseArrestFree {
  void operator()(house_arrest_client_private* c) const { house_arrest_client_free(c); }
};
struct AfcFree {
  void operator()(afc_client_private* c) const { afc_client_free(c); }
};
struct PlistFree {
  void operator()(void* p) const { plist_free(static_cast<plist_t>(p)); }
};

class UsbAfcFile final : public AfcFile {
 public:
  UsbAfcFile(afc_client_t afc, uint64_t handle) : afc_(afc), handle_(handle) {}
  ~UsbAfcFile() override { afc_file_close(afc_, handle_); }
  absl::StatusOr<size_t> Read(char* buf, size_t n) override {
    uint32_t got = 0;
    const afc_error_t e = afc_file_read(afc_, handle_, buf, static_cast<uint32_t>(std::min<size_t>(n, 1 << 20)), &got);
    if (e != AFC_E_SUCCESS) return absl::UnavailableError(absl::StrCat("AFC read: error ", static_cast<int>(e)));
    return static_cast<size_t>(got);
  }

 private:
  afc_client_t afc_;
  uint64_t handle_;
};

class UsbAfcSession final : public AfcSession {
 public:
  UsbAfcSession(std::unique_ptr<idevice_private, DeviceFree> device,
                std::unique_ptr<house_arrest_client_private, HouseArrestFree> arrest,
                std::unique_ptr<afc_client_private, AfcFree> afc)
      : device_(std::move(device)), arrest_(std::move(arrest)), afc_(std::move(afc)) {}
  ~UsbAfcSession() override {
    afc_.reset();     // before the house_arrest client it came from
    arrest_.reset();
    device_.reset();
  }

  absl::StatusOr<int64_t> FileSize(const std::string& path) override {
    char** info = nullptr;
    const afc_error_t e = afc_get_file_info(afc_.get(), path.c_str(), &info);
    if (e == AFC_E_OBJECT_NOT_FOUND) return absl::NotFoundError(absl::StrCat("no ", path, " in the app's Documents"));
    if (e != AFC_E_SUCCESS || info == nullptr) {
      return absl::UnavailableError(absl::StrCat("AFC file info of ", path, ": error ", static_cast<int>(e)));
    }
    int64_t size = -1;
    for (char** kv = info; kv[0] != nullptr && kv[1] != nullptr; kv += 2) {
      if (std::string(kv[0]) == "st_size") (void)absl::SimpleAtoi(kv[1], &size);
    }
    afc_dictionary_free(info);
    if (size < 0) return absl::DataLossError(absl::StrCat("AFC gave no size for ", path));
    return size;
  }

  absl::StatusOr<std::unique_ptr<AfcFile>> Open(const std::string& path) override {
    uint64_t handle = 0;
    const afc_error_t e = afc_file_open(afc_.get(), path.c_str(), AFC_FOPEN_RDONLY, &handle);
    if (e == AFC_E_OBJECT_NOT_FOUND) return absl::NotFoundError(absl::StrCat("no ", path, " in the app's Documents"));
    if (e != AFC_E_SUCCESS) return absl::UnavailableError(absl::StrCat("AFC open ", path, ": error ", static_cast<int>(e)));
    return std::unique_ptr<AfcFile>(new UsbAfcFile(afc_.get(), handle));
  }

 private:
  std::unique_ptr<idevice_private, DeviceFree> device_;
  std::unique_ptr<house_arrest_client_private, HouseArrestFree> arrest_;
  std::unique_ptr<afc_client_private, AfcFree> afc_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<AfcSession>> OpenAppDocumentsOverUsb(const std::string& udid, const std::string& app_id) {
  idevice_t raw_device = nullptr;
  if (idevice_new_with_options(&raw_device, udid.c_str(), IDEVICE_LOOKUP_USBMUX) != IDEVICE_E_SUCCESS) {
    return absl::UnavailableError(absl::StrCat("phone ", udid, " is not attached over USB (usbmuxd does not list it)"));
  }
  std::unique_ptr<idevice_private, DeviceFree> device(raw_device);
  house_arrest_client_t raw_arrest = nullptr;
  // Starting the service goes through lockdownd, which refuses a phone that has not trusted
  // this computer.
  const house_arrest_error_t he = house_arrest_client_start_service(device.get(), &raw_arrest, "duetd");
  if (he != HOUSE_ARREST_E_SUCCESS) {
    return absl::UnavailableError(absl::StrCat("phone ", udid, ": house_arrest did not start (error ", static_cast<int>(he),
                                               "; is the phone unlocked and does it trust this computer?)"));
  }
  std::unique_ptr<house_arrest_client_private, HouseArrestFree> arrest(raw_arrest);
  if (house_arrest_send_command(arrest.get(), "VendDocuments", app_id.c_str()) != HOUSE_ARREST_E_SUCCESS) {
    return absl::UnavailableError(absl::StrCat("phone ", udid, ": house_arrest VendDocuments failed"));
  }
  plist_t raw_result = nullptr;
  if (house_arrest_get_result(arrest.get(), &raw_result) != HOUSE_ARREST_E_SUCCESS || raw_result == nullptr) {
    return absl::UnavailableError(absl::StrCat("phone ", udid, ": no answer to VendDocuments"));
  }
  std::unique_ptr<void, PlistFree> result(raw_result);
  if (plist_t err = plist_dict_get_item(raw_result, "Error"); err != nullptr) {
    char* text = nullptr;
    plist_get_string_val(err, &text);
    const std::string why = text != nullptr ? text : "?";
    std::free(text);
    return absl::NotFoundError(absl::StrCat("phone ", udid, ": no Documents of ", app_id, " (", why, ")"));
  }
  afc_client_t raw_afc = nullptr;
  if (afc_client_new_from_house_arrest_client(arrest.get(), &raw_afc) != AFC_E_SUCCESS) {
    return absl::UnavailableError(absl::StrCat("phone ", udid, ": AFC over house_arrest did not open"));
  }
  std::unique_ptr<afc_client_private, AfcFree> afc(raw_afc);
  return std::unique_ptr<AfcSession>(new UsbAfcSession(std::move(device), std::move(arrest), std::move(afc)));
}

std::string DocumentsPathOf(const std::string& phone_path) {
  constexpr std::string_view kDocuments = "/Documents/";
  const size_t at = phone_path.rfind(kDocuments);
  if (at != std::string::npos) return "/" + phone_path.substr(at + kDocuments.size());
  return phone_path.empty() || phone_path[0] == '/' ? phone_path : "/" + phone_path;
}

absl::StatusOr<int64_t> FetchOverAfc(AfcSession* session, const std::string& phone_path, const std::string& dest) {
  const std::string path = DocumentsPathOf(phone_path);
  if (path.find("/../") != std::string::npos || path.size() < 2 || path.substr(path.size() - 3) == "/..") {
    return absl::InvalidArgumentError(absl::StrCat("phone path ", phone_path, " leaves the app's Documents"));
  }
  DUET_ASSIGN_OR_RETURN(const int64_t size, session->FileSize(path));
  DUET_ASSIGN_OR_RETURN(std::unique_ptr<AfcFile> file, session->Open(path));
  const std::string part = dest + ".part";
  DUET_ASSIGN_OR_RETURN(std::unique_ptr<WritableFile> out, WritableFile::Create(part));
  std::vector<char> buf(1 << 20);
  int64_t copied = 0;
  while (copied < size) {
    auto n = file->Read(buf.data(), buf.size());
    if (!n.ok()) return n.status();
    if (*n == 0) break;
    DUET_RETURN_IF_ERROR(out->Append(buf.data(), *n));
    copied += static_cast<int64_t>(*n);
  }
  if (copied != size) {
    out.reset();
    std::error_code ec;
    std::filesystem::remove(part, ec);
    return absl::DataLossError(absl::StrCat(path, " over USB: ", copied, " of ", size, " bytes"));
  }
  DUET_RETURN_IF_ERROR(out->Sync());
  out.reset();
  std::error_code ec;
  std::filesystem::rename(part, dest, ec);
  if (ec) return absl::InternalError(absl::StrCat("rename ", part, ": ", ec.message()));
  return copied;
}

}  // namespace duet
