// What calbenchd serves without the API: the dashboard's files (daemon/web/ and Debian's
// Chart.js) and the shipped sequences, embedded at build time (daemon/web/embed.cmake writes
// web_assets.cpp), so that the page needs no network and no files beside the binary.
#pragma once

#include <span>
#include <string_view>

namespace calbench::daemon {

struct WebAsset {
  std::string_view path;  // "/", "/dashboard.js", ...
  std::string_view content_type;
  std::string_view body;
};

struct ShippedSequence {
  std::string_view name;  // "quick-check.json"
  std::string_view text;
};

// nullptr when there is no such file.
const WebAsset* find_web_asset(std::string_view path);
std::span<const WebAsset> web_assets();
std::span<const ShippedSequence> shipped_sequences();

}  // namespace calbench::daemon
