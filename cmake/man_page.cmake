# The manual page rubble.1 from the CLI's own help (Debian 12 has help2man, but it is not among
# the build's packages; this is the part of it rubble needs): `rubble --help`, then each
# subcommand's `rubble SUB --help`, as preformatted sections.
#   cmake -DRUBBLE=build/apps/rubble -DOUT=rubble.1 -DVERSION=0.1.0 -P cmake/man_page.cmake
# Built by the target rubble_man (cmake/install.cmake); `man -l build/man/rubble.1` shows it.
foreach(var RUBBLE OUT VERSION)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "man_page.cmake: -D${var}=... is needed")
  endif()
endforeach()

function(rubble_help out)
  execute_process(COMMAND ${RUBBLE} ${ARGN} --help OUTPUT_VARIABLE text
    RESULT_VARIABLE rc ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "man_page.cmake: `rubble ${ARGN} --help` failed (${rc}): ${err}")
  endif()
  # CLI11 names the program as it was called (the build's path): the page names it `rubble`.
  string(REPLACE "${RUBBLE}" "rubble" text "${text}")
  # roff: a backslash is \e; a line starting with . or ' would be a request.
  string(REPLACE "\\" "\\e" text "${text}")
  string(REGEX REPLACE "(^|\n)([.'])" "\\1\\\\&\\2" text "${text}")
  string(REGEX REPLACE "\n+$" "" text "${text}")
  set(${out} "${text}" PARENT_SCOPE)
endfunction()

rubble_help(main)
# The subcommands: the names under CLI11's "Subcommands:" heading of the top-level help.
execute_process(COMMAND ${RUBBLE} --help OUTPUT_VARIABLE raw)
string(REGEX MATCH "[Ss][Uu][Bb][Cc][Oo][Mm][Mm][Aa][Nn][Dd][Ss]:\n(.*)" _ "${raw}")
set(subcommands)
string(REPLACE "\n" ";" lines "${CMAKE_MATCH_1}")
foreach(line IN LISTS lines)
  if(line MATCHES "^  ([a-z][a-z0-9_-]*)( |$)")
    list(APPEND subcommands ${CMAKE_MATCH_1})
  endif()
endforeach()
if(NOT subcommands)
  message(FATAL_ERROR "man_page.cmake: no subcommands in `rubble --help`:\n${raw}")
endif()

string(TIMESTAMP date "%Y-%m-%d" UTC)
set(page ".TH RUBBLE 1 \"${date}\" \"rubble ${VERSION}\" \"User Commands\"
.SH NAME
rubble \\- DEM simulation of progressive collapse in RC frames
.SH SYNOPSIS
.B rubble
.RI [ OPTIONS ]
.I SUBCOMMAND
.RI [ ARGS ...]
.SH DESCRIPTION
.nf
${main}
.fi
")
foreach(sub IN LISTS subcommands)
  rubble_help(help ${sub})
  string(APPEND page ".SH \"rubble ${sub}\"\n.nf\n${help}\n.fi\n")
endforeach()
string(APPEND page ".SH \"SEE ALSO\"
The manuals and the examples under the installation prefix:
.I share/rubble/docs/
and
.I share/rubble/examples/
(in /usr for the Debian package).
")
file(WRITE ${OUT} "${page}")
