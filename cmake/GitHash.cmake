# Writes OUT, a header defining KMPS_GIT_HASH: the source tree SRC's commit (12 digits), with "-dirty" when
# tracked files differ from it, or "unknown" outside a git checkout. Run at every build (src/CMakeLists.txt),
# not at configure time, so that the banner names the commit that was built; the file is rewritten only when the
# text changes, so an unchanged tree recompiles nothing.
execute_process(COMMAND git -C "${SRC}" rev-parse --short=12 HEAD
                OUTPUT_VARIABLE hash OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc)
if(NOT rc EQUAL 0 OR NOT hash)
  set(hash unknown)
else()
  execute_process(COMMAND git -C "${SRC}" status --porcelain --untracked-files=no
                  OUTPUT_VARIABLE changes OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(changes)
    string(APPEND hash "-dirty")
  endif()
endif()
set(text "#pragma once\n// Written by cmake/GitHash.cmake at build time.\n#define KMPS_GIT_HASH \"${hash}\"\n")
set(old "")
if(EXISTS "${OUT}")
  file(READ "${OUT}" old)
endif()
if(NOT old STREQUAL text)
  file(WRITE "${OUT}" "${text}")
endif()
