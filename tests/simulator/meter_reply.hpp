// The simulated 34401A's READ? reply ("+8.58E+00,+8.59E+00\n") as numbers, for the tests that
// talk to calbench-sim's meter model directly.
#pragma once

#include <cstdlib>
#include <string>
#include <vector>

inline std::vector<double> parse_readings(const std::string& reply) {
  std::vector<double> v;
  const char* p = reply.c_str();
  while (*p) {
    char* end = nullptr;
    v.push_back(std::strtod(p, &end));
    p = end;
    while (*p == ',' || *p == '\n' || *p == '\r') ++p;
  }
  return v;
}
