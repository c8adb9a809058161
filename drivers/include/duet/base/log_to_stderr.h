#pragma once
// Every Duet program logs to stderr: stdout is its answer alone (`--json` output a pipe can
// parse), whatever the log level.

#include "spdlog/sinks/stdout_color_sinks.h"
#include "spdlog/spdlog.h"

namespace duet {

// Call first in main(): replaces spdlog's default logger (stdout) by one on stderr, same pattern.
inline void LogToStderr() { spdlog::set_default_logger(spdlog::stderr_color_mt("duet")); }

}  // namespace duet
