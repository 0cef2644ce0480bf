// A second process writing to the record store at the same time as the test's (the concurrent
// certificates): issues one certificate for each of the runs PREFIX-0 .. PREFIX-(COUNT-1) of
// BENCH and prints each number on its own line. Exit 0 when every issue succeeded, 1 otherwise
// (the error on stderr).
//
//   store_worker LOCATION BENCH PREFIX COUNT
#include <iostream>
#include <string>

#include "calbench/store/record_store.hpp"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::cerr << "usage: store_worker LOCATION BENCH PREFIX COUNT\n";
    return 2;
  }
  try {
    const auto store = calbench::store::open_record_store(argv[1]);
    const int count = std::stoi(argv[4]);
    for (int i = 0; i < count; ++i) {
      const std::string run_id = std::string(argv[3]) + "-" + std::to_string(i);
      std::cout << store->issue_certificate(argv[2], run_id, "worker").number << std::endl;
    }
  } catch (const std::exception& error) {
    std::cerr << "store_worker: " << error.what() << "\n";
    return 1;
  }
  return 0;
}
