// Percent-escapes (RFC 3986 2.1) read as libpq and a URI's reader read them.
#pragma once

#include <string>
#include <string_view>

namespace calbench {

// `text` with each %XX (two hex digits, either case) replaced by its byte; a '%' that is not
// followed by two hex digits stays as it is.
std::string percent_decoded(std::string_view text);

}  // namespace calbench
