#include "daemon/service/phones.h"

#include <cmath>
#include <filesystem>
#include <functional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "duet/base/checksum.h"
#include "duet/base/status_macros.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// Seconds since midnight of a Live Link Face CSV timecode "hh:mm:ss:ff.fff" at `fps` frames.
std::optional<double> CsvSeconds(const std::string& tc, double fps) {
  const std::vector<std::string> p = absl::StrSplit(tc, ':');
  if (p.size() != 4) return std::nullopt;
  try {
    return std::stod(p[0]) * 3600 + std::stod(p[1]) * 60 + std::stod(p[2]) + std::stod(p[3]) / fps;
  } catch (...) {
    return std::nullopt;
  }
}

std::string BaseName(const std::string& path) {
  const size_t slash = path.find_last_of("/\\");
  std::string b = slash == std::string::npos ? path : path.substr(slash + 1);
  for (char& c : b) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) c = '_';
  }
  if (b.empty() || b[0] == '.') b = "file" + b;
  return b;
}

// Runs each job on a thread of its own, all at once, and waits on `clock` until every one is
// done: a watcher that takes part in virtual time never blocks outside the clock.
void RunAllOnClock(const Clock* clock, std::vector<std::function<void()>> jobs) {
  std::mutex mu;
  std::condition_variable cv;
  size_t left = jobs.size();
  std::vector<std::thread> threads;
  for (std::function<void()>& job : jobs) {
    threads.push_back(StartClockThread(clock, [&, job = std::move(job)] {
      job();
      {
        std::lock_guard<std::mutex> lock(mu);
        --left;
      }
      clock->NotifyAll(cv);
    }));
  }
  {
    std::unique_lock<std::mutex> lock(mu);
    while (!WaitUntilOr(*clock, lock, cv, clock->Now() + kNsPerSecond, [&] { return left == 0; })) {
    }
  }
  for (std::thread& t : threads) t.join();
}

constexpr size_t kSettledKept = 256;

}  // namespace

std::unique_ptr<PhoneTakes> PhoneTakes::Start(Studio* studio, AfcOpener afc,
                                              std::shared_ptr<const PhoneFileSource> originals) {
  std::unique_ptr<PhoneTakes> p(new PhoneTakes(studio, std::move(afc), std::move(originals)));
  for (Device* d : studio->devices()) {
    if (auto* phone = dynamic_cast<PhoneDevice*>(d)) p->phones_.push_back(phone);
  }
  if (!p->phones_.empty()) {
    p->events_ = studio->events().Subscribe(256, studio->clock());
    PhoneTakes* self = p.get();
    p->watcher_ = StartClockThread(studio->clock(), [self] { self->Watch(); });
  }
  return p;
}

bool PhoneTakes::Settled(const std::string& take_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  return settled_.count(take_id) > 0;
}

PhoneTakes::~PhoneTakes() {
  if (events_) studio_->events().Unsubscribe(events_);
  if (watcher_.joinable()) watcher_.join();
}

void PhoneTakes::Watch() {
  while (true) {
    std::optional<StudioEvent> e;
    if (!deferred_.empty()) {
      e = std::move(deferred_.front());
      deferred_.pop_front();
    } else {
      e = events_->Next(500, nullptr);
    }
    if (!e) {
      if (events_->closed()) return;
      continue;
    }
    if (e->type == StudioEvent::Type::kTakeChanged) OnTake(e->take);
  }
}

void PhoneTakes::WaitForStopFrame(const TakeInfo& take) {
  const std::optional<double> at = studio_->house().MonoOfFrame(static_cast<double>(*take.stop_frame));
  if (!at) return;
  const Clock* clock = studio_->clock();
  const MonoNs stop_ns = static_cast<MonoNs>(std::ceil(*at));
  while (clock->Now() < stop_ns) {
    const int64_t left_ms = (stop_ns - clock->Now() + kNsPerMs - 1) / kNsPerMs;
    auto e = events_->Next(static_cast<int>(std::min<int64_t>(left_ms, 500)), nullptr);
    if (!e) {
      if (events_->closed()) return;
      continue;
    }
    if (e->type != StudioEvent::Type::kTakeChanged) continue;  // the only events the watcher acts on
    deferred_.push_back(*e);  // handled once the stop is sent
    // A take that ended before its stop frame (aborted, failed) stops its phones now.
    if (e->type == StudioEvent::Type::kTakeChanged && e->take.id == take.id &&
        (e->take.state == TakeState::kAborted || e->take.state == TakeState::kFailed)) {
      return;
    }
  }
}

void PhoneTakes::SendStops(const TakeInfo& take, PhoneTake* t) {
  t->stop_sent = true;
  std::vector<absl::StatusOr<RecordStopResult>> stops(phones_.size(), absl::UnknownError("not sent"));
  std::vector<std::function<void()>> jobs;
  for (size_t i = 0; i < phones_.size(); ++i) jobs.push_back([&, i] { stops[i] = phones_[i]->RecordStop(); });
  RunAllOnClock(studio_->clock(), std::move(jobs));
  for (size_t i = 0; i < phones_.size(); ++i) {
    PhoneRecord& r = t->records[phones_[i]->config().actor];
    const absl::StatusOr<RecordStopResult>& stop = stops[i];
    if (!stop.ok()) {
      if (r.state.empty()) {
        r.state = "failed";
        r.detail = std::string(stop.status().message());
      }
      continue;
    }
    r.stop_timecode = stop->timecode;
    r.csv_phone_path = stop->csv_path;
    r.mov_phone_path = stop->mov_path;
    if (r.state.empty()) r.state = "not_fetched";
  }
  spdlog::debug("take {}: phones stopped", take.id);
  t->log_hold.reset();  // the stop's confirms are in the take's device log
}

void PhoneTakes::OnTake(const TakeInfo& take) {
  PhoneTake* t;
  {
    std::lock_guard<std::mutex> lock(mu_);
    t = &takes_[take.id];
  }
  if (take.state == TakeState::kRecording && !t->start_sent) {
    t->start_sent = true;
    // What the phones answer belongs in the take's device log: it stays open until they stopped.
    t->log_hold = studio_->HoldDeviceLog(take.id);
    std::vector<absl::Status> starts(phones_.size());
    std::vector<std::function<void()>> jobs;
    for (size_t i = 0; i < phones_.size(); ++i) {
      jobs.push_back([&, i] { starts[i] = phones_[i]->RecordStart(take.slate, take.take_number); });
    }
    RunAllOnClock(studio_->clock(), std::move(jobs));
    for (size_t i = 0; i < phones_.size(); ++i) {
      PhoneRecord& r = t->records[phones_[i]->config().actor];
      r.actor = phones_[i]->config().actor;
      if (const absl::Status& s = starts[i]; !s.ok()) {
        r.state = "failed";
        r.detail = std::string(s.message());
        spdlog::warn("take {}: {}", take.id, r.detail);
      } else {
        r.start_timecode = phones_[i]->state().last_timecode;
      }
    }
    return;
  }
  // The phones stop at the take's stop frame, while its device log is still open; a take that
  // ended otherwise stops them when it ends.
  if (take.state == TakeState::kStopping && take.stop_frame && t->start_sent && !t->stop_sent) {
    if (t->log_hold == nullptr) t->log_hold = studio_->HoldDeviceLog(take.id);
    WaitForStopFrame(take);
    SendStops(take, t);
  }
  const bool ended = take.state == TakeState::kFinalizing || take.state == TakeState::kComplete ||
                     take.state == TakeState::kFailed || take.state == TakeState::kAborted;
  if (ended && t->start_sent && !t->stop_sent) SendStops(take, t);
  if (take.state == TakeState::kComplete && t->stop_sent && !t->fetched) {
    t->fetched = true;
    std::vector<PhoneRecord> records;
    for (PhoneDevice* phone : phones_) {
      PhoneRecord& r = t->records[phone->config().actor];
      if (r.state == "not_fetched") FetchInto(phone, take, &r);
      records.push_back(r);
    }
    if (absl::Status s = SaveRecords(take.path, records); !s.ok()) spdlog::warn("take {}: phone records: {}", take.id, std::string(s.message()));
  }
  // A take that has ended needs nothing more from the watcher (a later fetch reads take.json).
  if (IsTerminal(take.state)) {
    std::lock_guard<std::mutex> lock(mu_);
    takes_.erase(take.id);
    if (settled_.size() >= kSettledKept) settled_.clear();
    settled_.insert(take.id);
  }
}

void PhoneTakes::FetchInto(PhoneDevice* phone, const TakeInfo& take, PhoneRecord* r) {
  const std::string actor = phone->config().actor;
  const std::string rel_dir = actor + "/phone";
  std::error_code ec;
  std::filesystem::create_directories(take.path + "/" + rel_dir, ec);
  r->files.clear();
  r->warnings.clear();
  std::string failure;
  // A phone configured by UDID hands its files over USB; when it is not on USB (or not trusted),
  // over the network, and the take says why.
  std::unique_ptr<AfcSession> usb;
  absl::StatusOr<PhoneRecord> original = absl::NotFoundError("not a replay");
  if (originals_ != nullptr) {
    // A replay: the original's record stands for the phone (and says how its files came).
    original = originals_->Original(take.id, actor);
    if (original.ok()) {
      for (const std::string& w : original->warnings) {
        if (w.starts_with("USB: ")) r->warnings.push_back(w);
      }
    }
  } else if (!phone->config().udid.empty() && afc_) {
    auto s = afc_(phone->config().udid, phone->config().app_id);
    if (s.ok()) {
      usb = std::move(*s);
    } else {
      r->warnings.push_back(absl::StrCat("USB: ", s.status().message(), "; fetched over the network"));
      spdlog::warn("{}/phone: {}; fetching over the network", actor, std::string(s.status().message()));
    }
  }
  for (const auto& [kind, phone_path] : {std::pair<std::string, std::string>{"blendshapes_csv", r->csv_phone_path},
                                          std::pair<std::string, std::string>{"reference_mov", r->mov_phone_path}}) {
    if (phone_path.empty()) continue;
    PhoneFileRecord f;
    f.kind = kind;
    f.phone_path = phone_path;
    f.file = rel_dir + "/" + BaseName(phone_path);
    const std::string dest = take.path + "/" + f.file;
    auto got = FetchFile(phone, usb.get(), originals_ != nullptr ? &original : nullptr, phone_path, dest);
    if (!got.ok()) {
      std::filesystem::remove(dest, ec);
      failure = absl::StrCat(kind, ": ", got.status().message());
      continue;
    }
    f.bytes = got->bytes;
    f.via = got->via;
    auto sha = Sha256File(dest);
    if (!sha.ok()) {
      failure = std::string(sha.status().message());
      continue;
    }
    f.sha256 = *sha;
    if (kind == "blendshapes_csv") {
      // The CSV's timecodes against the take's (same clock when the phone is jammed to house).
      auto csv = ReadPhoneCsv(dest);
      auto m = ReadManifest(take.path);
      if (!csv.ok()) {
        r->warnings.push_back(std::string(csv.status().message()));
      } else if (m.ok()) {
        const double fps = phone->config().face_rate.value();
        const double house_fps = static_cast<double>(m->house_rate_num) / static_cast<double>(m->house_rate_den);
        const double start_s = static_cast<double>(m->start_frame % static_cast<int64_t>(std::llround(house_fps * 86400))) / house_fps;
        const double stop_s = static_cast<double>(m->stop_frame % static_cast<int64_t>(std::llround(house_fps * 86400))) / house_fps;
        const auto first = CsvSeconds(csv->first_timecode, fps);
        const auto last = CsvSeconds(csv->last_timecode, fps);
        const double slack = 1.0 / house_fps;
        if (!first || !last) {
          r->warnings.push_back("phone CSV: unreadable timecodes");
        } else {
          if (*first > start_s + slack) {
            r->warnings.push_back(absl::StrFormat("phone CSV starts at %s, %.3f s after the take's start %s", csv->first_timecode,
                                                  *first - start_s, m->start_timecode));
          }
          if (*last < stop_s - 2 * slack) {
            r->warnings.push_back(absl::StrFormat("phone CSV ends at %s, %.3f s before the take's stop %s", csv->last_timecode,
                                                  stop_s - *last, m->stop_timecode));
          }
          if (*first < start_s - 60 || *first > stop_s + 60) {
            r->warnings.push_back("phone CSV timecodes are nowhere near the take's: is the phone on house timecode?");
          }
        }
      }
    }
    r->files.push_back(f);
  }
  for (const std::string& w : r->warnings) spdlog::warn("take {}: {}: {}", take.id, actor, w);
  if (failure.empty()) {
    r->state = "fetched";
    r->detail.clear();
  } else {
    r->state = "not_fetched";
    r->detail = failure;
    spdlog::warn("take {}: {}'s phone files not fetched: {} (duetctl take fetch-phone {})", take.id, actor, failure, take.id);
  }
}

absl::Status PhoneTakes::SaveRecords(const std::string& dir, const std::vector<PhoneRecord>& records,
                                     const CommandRecord* command) {
  std::lock_guard<std::mutex> lock(mu_);
  std::lock_guard<std::mutex> edit(ManifestEditMutex());
  auto m = ReadManifest(dir);
  if (!m.ok()) return m.status();
  for (const PhoneRecord& r : records) {
    bool replaced = false;
    for (PhoneRecord& old : m->phones) {
      if (old.actor == r.actor) {
        old = r;
        replaced = true;
      }
    }
    if (!replaced) m->phones.push_back(r);
  }
  if (command != nullptr) m->history.push_back(*command);
  m->updated_utc = UtcNow();
  return WriteManifest(dir, *m);
}

absl::StatusOr<PhoneTakes::Fetched> PhoneTakes::FetchFile(PhoneDevice* phone, AfcSession* usb,
                                                          const absl::StatusOr<PhoneRecord>* original,
                                                          const std::string& phone_path, const std::string& dest) {
  if (original != nullptr) {
    if (!original->ok()) return original->status();
    for (const PhoneFileRecord& f : (*original)->files) {
      if (f.phone_path != phone_path) continue;
      DUET_ASSIGN_OR_RETURN(const int64_t bytes, originals_->Copy(f, dest));
      return Fetched{bytes, f.via};
    }
    return absl::NotFoundError(absl::StrCat("the original take has no copy of ", phone_path));
  }
  if (usb == nullptr) {
    DUET_ASSIGN_OR_RETURN(const int64_t bytes, phone->Fetch(phone_path, dest));
    return Fetched{bytes, "network"};
  }
  absl::StatusOr<int64_t> got = absl::UnknownError("not tried");
  const int tries = std::max(1, phone->config().retries);
  for (int attempt = 0; attempt < tries; ++attempt) {
    got = FetchOverAfc(usb, phone_path, dest);
    if (got.ok() || got.status().code() == absl::StatusCode::kNotFound ||
        got.status().code() == absl::StatusCode::kInvalidArgument) {
      break;
    }
    spdlog::warn("{}/phone: {} over USB (try {} of {}): {}", phone->config().actor, phone_path, attempt + 1, tries,
                 std::string(got.status().message()));
  }
  if (!got.ok()) return got.status();
  return Fetched{*got, "usb"};
}

absl::StatusOr<std::vector<PhoneRecord>> PhoneTakes::FetchPhoneFiles(const std::string& take_id, const std::string& who) {
  auto take = studio_->GetTake(take_id);
  if (!take.ok()) return take.status();
  auto m = ReadManifest(take->first.path);
  if (!m.ok()) return m.status();
  if (m->state != "complete") return absl::FailedPreconditionError(absl::StrCat("take ", take_id, " is ", m->state));
  std::vector<PhoneRecord> records = m->phones;
  for (PhoneRecord& r : records) {
    if (r.state == "fetched") continue;
    if (r.csv_phone_path.empty() && r.mov_phone_path.empty()) continue;  // the phone never named its files
    for (PhoneDevice* phone : phones_) {
      if (phone->config().actor == r.actor) FetchInto(phone, take->first, &r);
    }
  }
  const CommandRecord command{UtcAt(studio_->clock()->UtcNs()), who.empty() ? "local" : who, "fetch-phone", ""};
  DUET_RETURN_IF_ERROR(SaveRecords(take->first.path, records, &command));
  return records;
}

}  // namespace duet
