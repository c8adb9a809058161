#pragma once
// Inside the livelink driver: liblo's decoded arguments to an OscReply (duet/drivers/livelink.h),
// shared by the phone device's OSC server and DecodeOscReply.

#include <lo/lo.h>

#include "duet/drivers/livelink.h"

namespace duet {

OscReply ReadOscReply(const char* path, const char* types, lo_arg** argv, int argc);

}  // namespace duet
