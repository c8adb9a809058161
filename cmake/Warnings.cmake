# Applied to Duet's own targets only (generated code is built without them).
function(duet_warnings target)
  # Designated initializers ({.slate = "x"}) leave the other fields at their defaults on
  # purpose; -Wextra's missing-field-initializers would flag every one of them.
  # -Wshadow=local is GCC's; clang (the fuzz build) has no such form.
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers
                                           $<$<CXX_COMPILER_ID:GNU>:-Wshadow=local> -Wnon-virtual-dtor)
endfunction()
