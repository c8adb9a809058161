#include "duet/drivers/registry.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/drivers/v4l2.h"

namespace duet {

using nlohmann::json;

const char* BackendRoleName(BackendRole role) {
  switch (role) {
    case BackendRole::kHouse: return "house";
    case BackendRole::kMics: return "mics";
    case BackendRole::kLtcOut: return "ltc_out";
    case BackendRole::kRig: return "video";
    case BackendRole::kMocap: return "mocap";
    case BackendRole::kPhone: return "phone";
  }
  return "?";
}

absl::Status BackendRegistry::Register(Backend backend) {
  const auto key = std::make_pair(backend.role, backend.name);
  if (backends_.count(key)) {
    return absl::AlreadyExistsError(absl::StrCat(BackendRoleName(backend.role), " backend ", backend.name, " twice"));
  }
  backends_.emplace(key, std::move(backend));
  return absl::OkStatus();
}

absl::StatusOr<const Backend*> BackendRegistry::Find(BackendRole role, const std::string& name) const {
  auto it = backends_.find({role, name});
  if (it == backends_.end()) {
    return absl::NotFoundError(absl::StrCat("no ", BackendRoleName(role), " backend '", name, "' (registered: ",
                                            absl::StrJoin(Names(role), ", "), ")"));
  }
  return &it->second;
}

std::vector<std::string> BackendRegistry::Names(BackendRole role) const {
  std::vector<std::string> out;
  for (const auto& [key, b] : backends_) {
    if (key.first == role) out.push_back(key.second);
  }
  return out;
}

absl::Status BackendRegistry::RegisterFamily(BackendFamily family) {
  for (const BackendFamily& f : families_) {
    if (f.name == family.name) return absl::AlreadyExistsError(absl::StrCat("backend family ", family.name, " twice"));
  }
  families_.push_back(std::move(family));
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const BackendConfig>> BackendRegistry::Parse(BackendRole role, const std::string& name,
                                                                            const BackendParseInput& in,
                                                                            const std::vector<std::string>& generic) const {
  auto b = Find(role, name);
  if (!b.ok()) return absl::InvalidArgumentError(absl::StrCat(in.where, ".backend: ", b.status().message()));
  if (!in.block.is_object()) return absl::InvalidArgumentError(absl::StrCat(in.where, " must be an object"));
  for (auto it = in.block.begin(); it != in.block.end(); ++it) {
    const std::string& k = it.key();
    if (std::find(generic.begin(), generic.end(), k) != generic.end()) continue;
    if (std::find((*b)->keys.begin(), (*b)->keys.end(), k) != (*b)->keys.end()) continue;
    return absl::InvalidArgumentError(absl::StrCat("unknown config key ", in.where, ".", k, " for backend ", name));
  }
  if (!(*b)->parse) return std::shared_ptr<const BackendConfig>();
  return (*b)->parse(in);
}

absl::Status BackendRegistry::Validate(BackendRole role, const std::string& name, const json& block,
                                       const std::string& where, const std::vector<std::string>& generic) const {
  const ImageMode mode{640, 480, {30, 1}};
  return Parse(role, name, BackendParseInput{block, where, &mode, &mode}, generic).status();
}

FamilyConfigs::FamilyConfigs(const FamilyConfigs& other) { *this = other; }

FamilyConfigs& FamilyConfigs::operator=(const FamilyConfigs& other) {
  if (this == &other) return *this;
  by_family_.clear();
  for (const auto& [name, config] : other.by_family_) by_family_[name] = config->Clone();
  return *this;
}

void FamilyConfigs::Set(const std::string& family, std::unique_ptr<BackendConfig> config) {
  by_family_[family] = std::move(config);
}

const BackendConfig* FamilyConfigs::Find(const std::string& family) const {
  auto it = by_family_.find(family);
  return it == by_family_.end() ? nullptr : it->second.get();
}

void RegisterHardwareBackends(BackendRegistry* registry) {
  RegisterTimecodeBackends(registry);
  RegisterAlsaBackends(registry);
  RegisterViconBackend(registry);
  RegisterV4l2Backend(registry, v4l2::SystemSyscalls());
  RegisterLiveLinkBackend(registry);
}

}  // namespace duet
