# Applied to Duet's own targets only (generated code is built without them).
function(duet_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter
                                           -Wshadow=local -Wnon-virtual-dtor)
endfunction()
