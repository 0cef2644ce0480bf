// Writes the example data set to standard output: make-paper-example >
// calibration/data/paper-example.csv
#include <iostream>

#include "calbench/calibration/paper_example.hpp"

int main() {
  std::cout << calbench::calibration::make_paper_example_csv();
  return std::cout.good() ? 0 : 1;
}
