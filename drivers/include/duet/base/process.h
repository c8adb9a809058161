#pragma once
// What the kernel says about this process.

#include <cstdint>

namespace duet {

// The process's peak resident set size since its exec (/proc/self/status VmHWM), in bytes; -1
// when the kernel does not say. Unlike getrusage()'s ru_maxrss it does not carry over what a
// forking parent had resident.
int64_t PeakResidentBytes();

}  // namespace duet
