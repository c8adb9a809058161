#pragma once
// The generator's view of any mocap skeleton, and the way back.
//
// The model frame: centimetres, +Y up, the hips as the root joint with three position and three
// rotation channels, the root's own axes along the body (X to the actor's left, Y up the spine,
// Z forward: the studio skeleton's convention, which the motion representation's heading and
// the facing flags read). Joints below the hips keep their bones, channels and rotations; only
// the hips' direct children are re-expressed in the new root axes. Joints above the hips (a
// static `joint_Root`) are folded into the root; joints beside the hips' subtree are dropped.
//
// ToSource gives model frames back on the source skeleton exactly as it was: its hierarchy,
// bone lengths, channel orders, units and up axis, the joints above and beside the hips at the
// values of the source's first frame. For the studio skeleton both directions are the identity
// and return the frames unchanged. docs/generator.md, "Skeletons".

#include <array>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/motion/bvh.h"
#include "generator/motion/skeleton_map.h"

namespace duet::motion {

class SkeletonConformer {
 public:
  // What a model file keeps to rebuild a conformer without the source motion.
  struct Saved {
    std::string source_bvh;           // the source hierarchy with one frame: the reference values
    std::map<std::string, std::string> joints;  // role name -> source joint name
    std::string units;
    double cm_per_unit = 1;
    int up_axis = 1, up_sign = 1;
    std::array<double, 9> basis{1, 0, 0, 0, 1, 0, 0, 0, 1};  // root axes in the source hips' frame, row-major
    Vec3 head_forward{0, 0, 1};       // the head's forward axis in its own frame
  };

  // INVALID_ARGUMENT when the hips have no position channels below a joint that has them (the
  // way back could not put the motion anywhere), or when left and right cannot be told apart.
  static absl::StatusOr<SkeletonConformer> Make(const Bvh& source, const SkeletonReading& reading);
  static absl::StatusOr<SkeletonConformer> FromSaved(const Saved& saved);
  // The conformer of a skeleton already in the model frame (the studio's): the identity.
  static absl::StatusOr<SkeletonConformer> Identity(const Skeleton& skeleton);
  Saved Save() const;

  bool identity() const { return identity_; }
  const Skeleton& model() const { return model_; }
  const Skeleton& source() const { return source_; }
  const SkeletonReading& reading() const { return reading_; }
  // A role's joint in the model skeleton.
  int model_joint(JointRole r) const { return model_roles_[static_cast<size_t>(r)]; }
  const Vec3& head_forward() const { return head_forward_; }

  std::vector<std::vector<double>> ToModel(const std::vector<std::vector<double>>& source_frames) const;
  std::vector<std::vector<double>> ToSource(const std::vector<std::vector<double>>& model_frames) const;

 private:
  absl::Status Build(const std::vector<double>& reference);

  Skeleton source_, model_;
  SkeletonReading reading_;
  std::vector<double> reference_;      // source channel values for the joints not in the model
  std::vector<int> ancestors_;         // source joints above the hips, root first
  std::vector<int> model_to_source_;   // per model joint
  std::vector<int> hips_children_;     // model joints whose parent is the root
  Mat3 up_;                            // source world -> model world (rotation)
  Mat3 basis_;                         // model root axes in the source hips' frame
  Vec3 head_forward_{0, 0, 1};
  std::array<int, kJointRoles> model_roles_{};
  bool identity_ = false;
};

}  // namespace duet::motion
