#pragma once
// What a skeleton is, read from any mocap convention: which joints are the hips, head, hands and
// feet (by the name patterns of the common conventions in the table in skeleton_map.cc: Vicon,
// Shogun, Bandai Namco, Mixamo, CMU, the studio skeleton), the units its offsets are in, and
// which axis is up. For the loader, `duet inspect` and the metrics; docs/generator.md.

#include <array>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/motion/bvh.h"

namespace duet::motion {

enum class JointRole { kHips = 0, kHead, kLeftHand, kRightHand, kLeftFoot, kRightFoot };
inline constexpr size_t kJointRoles = 6;
// "hips", "head", "left_hand", "right_hand", "left_foot", "right_foot".
const char* JointRoleName(JointRole r);

struct SkeletonReading {
  std::array<int, kJointRoles> joints{};  // index into Skeleton::joints, per JointRole
  std::string units;                      // "cm", "m", "mm", "in"
  double cm_per_unit = 1;
  int up_axis = 1;                        // 0 x, 1 y, 2 z
  int up_sign = 1;                        // +1 or -1
  std::vector<std::string> warnings;      // e.g. a static root joint above the hips
  int joint(JointRole r) const { return joints[static_cast<size_t>(r)]; }
  std::string UpName() const;             // "+Y", "-Z", ...
};

// Reads `bvh`'s skeleton. `overrides` maps a role name ("hips", ...) to a joint name, over the
// table. The hips: the joint the table names, else the first joint with position channels whose
// position moves. Units from the bones' length from the head through the hips to a foot (an adult's is 1-2.5 m), up from
// the direction feet to head in the motion (the rest pose's without frames). INVALID_ARGUMENT naming every role no joint was found for (and
// the names looked for), an override naming no joint, or a length no unit explains.
absl::StatusOr<SkeletonReading> ReadSkeleton(const Bvh& bvh, const std::map<std::string, std::string>& overrides = {});

// A joint name reduced for matching: lower case, letters and digits only, a namespace prefix
// ("mixamorig:", "Skeleton1:") dropped.
std::string NormalizedJointName(const std::string& name);

}  // namespace duet::motion
