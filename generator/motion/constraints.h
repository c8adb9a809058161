#pragma once
// What the action labels promise about the root, held in generated motion: on a STAND stretch
// the actor stays within a step of where the stretch began (the root's ground steps are limited
// to what standing actors in the training data did, and leak back toward that point) and the hips stay near the actor's standing height (their deviation from it
// softly limited). SIT and WALK frames are left as sampled. The generator applies this after
// decoding (GenerateOptions::action_constraints); docs/generator.md, "Label constraints".

#include <vector>

#include "duet/motion/actions.h"
#include "duet/motion/bvh.h"

namespace duet::motion {

struct ActionConstraints {
  double return_per_frame = 0.05;  // fraction of the distance from the stretch's start given back each frame
  double hip_band_cm = 12;         // the largest hip deviation from standing height (tanh-limited)
  double max_step_cm = 0;          // a standing actor's largest ground step per frame (0: no limit)
};

// `frames` on a skeleton whose root carries position channels (the model frame: cm, Y up).
// `standing_height_cm` <= 0: the median hip height of the STAND frames as generated.
void ConstrainToActions(const Skeleton& s, std::vector<std::vector<double>>* frames, const std::vector<Action>& actions,
                        double standing_height_cm, const ActionConstraints& c = {});

}  // namespace duet::motion
