// CheckTextFields: whether every text field of a request is UTF-8.
//
// The C++ stubs carry the API's string fields as bytes (proto/cmake/wire_copy.cmake),
// so that a request with bad text reaches the server, which answers INVALID_ARGUMENT
// naming the field instead of the parser's empty INTERNAL. Every handler checks its
// request with this before it reads a field.
// Thread safety: safe from any thread.
#pragma once

#include <google/protobuf/message.h>

#include "vtim/base/status.h"

namespace vtim {

// Whether s[0, n) is well-formed UTF-8 (no overlong forms, no surrogates, at most
// U+10FFFF); if not, *bad is the offset of the first byte of the bad sequence.
bool IsUtf8(const char* s, size_t n, size_t* bad);

// OK, or InvalidArgument "FIELD: not UTF-8 text (byte N of M)" for the first bytes
// field of `m` (nested messages too; FIELD like "wheels[2].name") that is not UTF-8.
// Message types without such a field anywhere below them are not walked, so a large
// request of numbers costs nothing.
Status CheckTextFields(const google::protobuf::Message& m);

}  // namespace vtim
