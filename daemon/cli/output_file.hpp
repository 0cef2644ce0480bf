// Writing a result file so that a reader never sees half of it: write beside, then rename.
#pragma once

#include <filesystem>
#include <string>

namespace calbench::cli {

// Throws std::runtime_error naming the path and the reason.
void write_file_atomically(const std::filesystem::path& path, const std::string& contents);

}  // namespace calbench::cli
