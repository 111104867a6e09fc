# Writes the C++ stubs' copy of the API: every `string` field becomes `bytes`. The two
# are one wire format; protobuf's C++ parser refuses a request whose string field is not
# UTF-8 before the server sees it (INTERNAL, no message), while a bytes field reaches the
# server, which checks it and names the field (server/src/text_fields.h). Python and
# other clients use the API as written.
#   cmake -DIN=terrain.proto -DOUT=copy/terrain.proto -P wire_copy.cmake
file(READ "${IN}" text)
string(REGEX REPLACE "(\n[ \t]*)string([ \t])" "\\1bytes\\2" text "${text}")
string(REGEX REPLACE "(\n[ \t]*repeated[ \t]+)string([ \t])" "\\1bytes\\2" text "${text}")
string(REGEX MATCH "\n[ \t]*(repeated[ \t]+)?string[ \t]" left "${text}")
if(left)
  message(FATAL_ERROR "wire_copy.cmake: a string field of ${IN} was left as string")
endif()
file(WRITE "${OUT}.tmp" "// Generated from ${IN} by proto/cmake/wire_copy.cmake: strings as bytes.\n${text}")
file(RENAME "${OUT}.tmp" "${OUT}")
