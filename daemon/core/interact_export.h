#pragma once
// The rest of a take's export/ in the InterAct dataset layout, from the recorded mocap:
//   export/<actor>.bvh   each actor's skeleton at the house rate from the start timecode: the
//                        recorded object poses turned into parent-relative joint rotations
//                        through the studio skeleton (duet/motion/studio_skeleton.h)
//   export/actions.csv   per house frame, SIT / WALK / STAND per actor from hip height and
//                        horizontal speed (duet/motion/actions.h)
//   export/scenario.json the take's scenario record

#include <map>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "daemon/core/manifest.h"
#include "duet/base/file.h"
#include "duet/motion/bvh.h"

namespace duet {

// Appends ExportRecords for what it writes. Frames without mocap (gaps) repeat the last pose
// and are counted in the returned notes.
// `skeletons`: per actor, the hierarchy and offsets to write on (default: the studio skeleton).
absl::Status WriteInteractExport(const std::string& bundle_dir, TakeManifest* m,
                                 std::shared_ptr<WriteBudget> budget,
                                 const std::map<std::string, motion::Skeleton>& skeletons = {});

}  // namespace duet
