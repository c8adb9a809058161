#pragma once
// The actors' phones (Live Link Face) in each take: when a take starts recording, every phone
// gets /Slate, /Take and /RecordStart; when the take has passed its stop frame, /RecordStop; when
// it is complete, the blendshape CSV and reference MOV the phone named are fetched into
// `<actor>/phone/` and listed in take.json (`phones`), and the CSV's timecodes are checked against
// the take's start and stop (a mismatch is a recorded warning). A phone that does not confirm
// is a device fault on the take, never a blocked take: its record says what failed, and
// FetchPhoneFiles (`duetctl take fetch-phone ID`) tries again later.

#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/manifest.h"
#include "daemon/core/studio.h"
#include "duet/drivers/livelink.h"
#include "duet/drivers/livelink_afc.h"

namespace duet {

class PhoneTakes {
 public:
  // Drives every PhoneDevice among the studio's devices; `studio` is borrowed until destruction.
  // A phone configured by UDID hands its files over USB through `afc` (the network's /Transport
  // when the phone is not on USB).
  static std::unique_ptr<PhoneTakes> Start(Studio* studio, AfcOpener afc = OpenAppDocumentsOverUsb);
  ~PhoneTakes();

  // Fetches the files of a finished take's phones whose files are not in the bundle yet, and
  // rewrites their records in take.json. The records as they stand after it.
  absl::StatusOr<std::vector<PhoneRecord>> FetchPhoneFiles(const std::string& take_id);
  size_t phones() const { return phones_.size(); }

 private:
  struct PhoneTake {
    bool start_sent = false, stop_sent = false, fetched = false;
    std::map<std::string, PhoneRecord> records;  // by actor
  };
  PhoneTakes(Studio* studio, AfcOpener afc) : studio_(studio), afc_(std::move(afc)) {}
  // One file into `dest`: over USB when the phone has a UDID and is there, else /Transport.
  absl::StatusOr<int64_t> FetchFile(PhoneDevice* phone, AfcSession* usb, const std::string& phone_path,
                                    const std::string& dest);
  void Watch();
  void OnTake(const TakeInfo& take);
  // Fetches `r`'s files into the bundle at `dir`; updates `r`.
  void FetchInto(PhoneDevice* phone, const TakeInfo& take, PhoneRecord* r);
  absl::Status SaveRecords(const std::string& dir, const std::vector<PhoneRecord>& records);

  Studio* const studio_;
  const AfcOpener afc_;
  std::vector<PhoneDevice*> phones_;
  std::shared_ptr<EventBus::Subscription> events_;
  std::thread watcher_;
  std::mutex mu_;  // takes_ and take.json rewrites
  std::map<std::string, PhoneTake> takes_;
};

}  // namespace duet
