// described_postgres_location and open_postgres_connection (connections.hpp) through the module
// calbench_store_postgresql.so (postgres_module.hpp), loaded once, the first time a program reads
// a postgresql: location.
#include "postgres_module.hpp"

#include <dlfcn.h>

#include <filesystem>
#include <string>
#include <system_error>

#include "calbench/store/record_store.hpp"
#include "connections.hpp"

namespace calbench::store {

namespace {

namespace fs = std::filesystem;

using Connect = sql::Connection* (*)(const Location&);
using Describe = void (*)(const Location&, Location&);
using Build = const char* (*)();

struct PostgresModule {
  Connect connect = nullptr;
  Describe describe = nullptr;
  std::string path;   // where it was looked for
  std::string error;  // why it cannot be used, when connect is null
};

PostgresModule load_module() {
  PostgresModule module;
  // bin/../lib/calbench/calbench_store_postgresql.so beside the running program.
  std::error_code ec;
  const fs::path program = fs::read_symlink("/proc/self/exe", ec);
  if (ec) {
    module.path = "BIN/" + std::string(postgres_module_dir_from_bin) + "/" +
                  std::string(postgres_module_file);
    module.error =
        "the running program's directory is unknown (/proc/self/exe: " + ec.message() + ")";
    return module;
  }
  module.path = (program.parent_path() / postgres_module_dir_from_bin / postgres_module_file)
                    .lexically_normal()
                    .string();
  // Kept loaded for the life of the program: its connections' code is in it.
  void* handle = ::dlopen(module.path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = ::dlerror();
    module.error = why != nullptr ? why : "dlopen failed";
    return module;
  }
  const auto build = reinterpret_cast<Build>(::dlsym(handle, "calbench_store_postgresql_build"));
  const auto connect =
      reinterpret_cast<Connect>(::dlsym(handle, "calbench_store_postgresql_connect"));
  const auto describe =
      reinterpret_cast<Describe>(::dlsym(handle, "calbench_store_postgresql_describe"));
  if (build == nullptr || connect == nullptr || describe == nullptr) {
    module.error =
        "it is not calbench's PostgreSQL module (no calbench_store_postgresql_build, "
        "calbench_store_postgresql_describe or calbench_store_postgresql_connect)";
    return module;
  }
  const std::string theirs = build();
  const std::string ours = CALBENCH_STORE_POSTGRESQL_BUILD;
  if (theirs != ours) {
    module.error = "it was built as \"" + theirs + "\", this program as \"" + ours + "\"";
    return module;
  }
  module.connect = connect;
  module.describe = describe;
  return module;
}

// Loaded, or found unusable, once for the life of the program (a calbenchd started without its
// module is restarted once the module is installed: the package installs both together).
const PostgresModule& postgres_module() {
  static const PostgresModule module = load_module();
  return module;
}

// The module, or a StoreError bad_location naming the location, the module's path and why it
// cannot be used.
const PostgresModule& usable_module(const Location& location) {
  const PostgresModule& module = postgres_module();
  if (module.connect == nullptr) {
    throw StoreError(StoreError::Kind::bad_location, "the record store " + location.display +
                                                         " needs calbench's PostgreSQL module " +
                                                         module.path +
                                                         ", which cannot be used: " + module.error);
  }
  return module;
}

}  // namespace

Location described_postgres_location(const Location& location) {
  Location described;
  usable_module(location).describe(location, described);
  return described;
}

std::unique_ptr<sql::Connection> open_postgres_connection(const Location& location) {
  return std::unique_ptr<sql::Connection>(usable_module(location).connect(location));
}

}  // namespace calbench::store
