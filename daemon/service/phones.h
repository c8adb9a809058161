#pragma once
// The actors' phones (Live Link Face) in each take: when a take starts recording, every phone
// gets /Slate, /Take and /RecordStart; when the take has passed its stop frame, /RecordStop; when
// it is complete, the blendshape CSV and reference MOV the phone named are fetched into
// `<actor>/phone/` and listed in take.json (`phones`), and the CSV's timecodes are checked against
// the take's start and stop (a mismatch is a recorded warning). A phone that does not confirm
// is a device fault on the take, never a blocked take: its record says what failed, and
// FetchPhoneFiles (`duetctl take fetch-phone ID`) tries again later.
//
// The watcher and the commands it sends run on the studio's clock (a replay's virtual time
// waits for them). A replay has no phone to fetch from: it is given the original take's copies
// of what the phones handed over (PhoneFileSource).

#include <deque>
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

// What the phones of a recorded take handed over, for its replay: the original bundle's own
// copies. Thread-safe.
class PhoneFileSource {
 public:
  virtual ~PhoneFileSource() = default;
  // The original take's record of `actor`'s phone; NOT_FOUND when that take had none.
  virtual absl::StatusOr<PhoneRecord> Original(const std::string& take_id, const std::string& actor) const = 0;
  // Copies the original's file `f` to `dest`, checked against its recorded SHA-256; its size.
  virtual absl::StatusOr<int64_t> Copy(const PhoneFileRecord& f, const std::string& dest) const = 0;
};

class PhoneTakes {
 public:
  // Drives every PhoneDevice among the studio's devices; `studio` is borrowed until destruction.
  // A phone configured by UDID hands its files over USB through `afc` (the network's /Transport
  // when the phone is not on USB).
  // With `originals` (a replay), files come from there instead of USB or the network.
  static std::unique_ptr<PhoneTakes> Start(Studio* studio, AfcOpener afc = OpenAppDocumentsOverUsb,
                                           std::shared_ptr<const PhoneFileSource> originals = nullptr);
  ~PhoneTakes();

  // Fetches the files of a finished take's phones whose files are not in the bundle yet, and
  // rewrites their records in take.json. The records as they stand after it.
  // `who` (the caller) goes into take.json's history.
  absl::StatusOr<std::vector<PhoneRecord>> FetchPhoneFiles(const std::string& take_id, const std::string& who = "");
  size_t phones() const { return phones_.size(); }
  // Whether the take `take_id` has ended and its phones' records are written (a replay waits for
  // it before it calls the take done).
  bool Settled(const std::string& take_id) const;

 private:
  struct PhoneTake {
    bool start_sent = false, stop_sent = false, fetched = false;
    std::map<std::string, PhoneRecord> records;  // by actor
    std::shared_ptr<void> log_hold;  // Studio::HoldDeviceLog until the phones stopped
  };
  PhoneTakes(Studio* studio, AfcOpener afc, std::shared_ptr<const PhoneFileSource> originals)
      : studio_(studio), afc_(std::move(afc)), originals_(std::move(originals)) {}
  struct Fetched {
    int64_t bytes = 0;
    std::string via;  // PhoneFileRecord::via
  };
  // One file into `dest`: over USB when the phone has a UDID and is there, else /Transport; in a
  // replay, the original's copy of it (`original`: the original take's record).
  absl::StatusOr<Fetched> FetchFile(PhoneDevice* phone, AfcSession* usb, const absl::StatusOr<PhoneRecord>* original,
                                    const std::string& phone_path, const std::string& dest);
  void Watch();
  void OnTake(const TakeInfo& take);
  // Until the house clock reaches `take`'s stop frame, or the take ends before it; the events
  // that came meanwhile are handled after.
  void WaitForStopFrame(const TakeInfo& take);
  // /RecordStop to every phone (all at once), their answers into `t`'s records.
  void SendStops(const TakeInfo& take, PhoneTake* t);
  // Fetches `r`'s files into the bundle at `dir`; updates `r`.
  void FetchInto(PhoneDevice* phone, const TakeInfo& take, PhoneRecord* r);
  absl::Status SaveRecords(const std::string& dir, const std::vector<PhoneRecord>& records,
                           const CommandRecord* command = nullptr);

  Studio* const studio_;
  const AfcOpener afc_;
  const std::shared_ptr<const PhoneFileSource> originals_;
  std::vector<PhoneDevice*> phones_;
  std::shared_ptr<EventBus::Subscription> events_;
  std::thread watcher_;
  std::deque<StudioEvent> deferred_;  // the watcher's own: take changes only, a handful per take
  mutable std::mutex mu_;  // takes_, settled_ and take.json rewrites
  std::map<std::string, PhoneTake> takes_;
  std::set<std::string> settled_;  // takes that ended, their records written
};

}  // namespace duet
