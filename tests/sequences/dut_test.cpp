// The sequence's DUT (metadata.dut) and its equipment override: decoded, and refused with their
// pointers when malformed; sensor_serial stays free text naming no DUT.
#include <gtest/gtest.h>

#include "test_support.hpp"

namespace calbench::sequences::test {
namespace {

using json = nlohmann::json;

TEST(SequenceDut, ASerialAloneNamesAKnownDut) {
  json d = valid_sequence();
  d["metadata"] = {{"sensor_serial", "paper-multisensor"}, {"dut", {{"serial", "SN-1"}}}};
  const Sequence s = parse_sequence(d.dump(), "t.json", sim_bench());
  ASSERT_TRUE(s.metadata.dut);
  EXPECT_EQ(s.metadata.dut->serial, "SN-1");
  EXPECT_FALSE(s.metadata.dut->register_unknown);
  EXPECT_EQ(s.metadata.sensor_serial, "paper-multisensor");
  EXPECT_FALSE(s.metadata.equipment_override);
}

TEST(SequenceDut, RegisterCarriesWhatTheDutIsAddedWith) {
  json d = valid_sequence();
  d["metadata"] = {{"dut",
                    {{"serial", "SN-2"},
                     {"register",
                      {{"manufacturer", "Analog Devices"},
                       {"model", "ADXL355"},
                       {"owner", "lab"},
                       {"customer", "ACME"},
                       {"notes", "new"}}}}},
                   {"equipment_override", true}};
  const Sequence s = parse_sequence(d.dump(), "t.json", sim_bench());
  ASSERT_TRUE(s.metadata.dut);
  EXPECT_TRUE(s.metadata.dut->register_unknown);
  EXPECT_EQ(s.metadata.dut->manufacturer, "Analog Devices");
  EXPECT_EQ(s.metadata.dut->model, "ADXL355");
  EXPECT_EQ(s.metadata.dut->owner, "lab");
  EXPECT_EQ(s.metadata.dut->customer, "ACME");
  EXPECT_EQ(s.metadata.dut->notes, "new");
  EXPECT_TRUE(s.metadata.equipment_override);
  // An empty register object asks to register too.
  d["metadata"]["dut"]["register"] = json::object();
  EXPECT_TRUE(parse_sequence(d.dump(), "t.json", sim_bench()).metadata.dut->register_unknown);
}

TEST(SequenceDut, NoDutWithoutTheKey) {
  const Sequence s = parse_sequence(valid_sequence().dump(), "t.json", sim_bench());
  EXPECT_FALSE(s.metadata.dut);
}

TEST(SequenceDut, AMalformedDutIsRefusedAtItsPointer) {
  const auto pointers = [](const json& metadata) {
    json d = valid_sequence();
    d["metadata"] = metadata;
    std::vector<std::string> out;
    for (const ValidationError& e : validate(d)) out.push_back(e.pointer);
    return out;
  };
  EXPECT_EQ(pointers({{"dut", json::object()}}), std::vector<std::string>{"/metadata/dut/serial"});
  EXPECT_EQ(pointers({{"dut", {{"serial", ""}}}}),
            std::vector<std::string>{"/metadata/dut/serial"});
  EXPECT_EQ(pointers({{"dut", "SN-1"}}), std::vector<std::string>{"/metadata/dut"});
  EXPECT_EQ(pointers({{"dut", {{"serial", "S"}, {"register", {{"colour", "red"}}}}}}),
            std::vector<std::string>{"/metadata/dut/register/colour"});
  EXPECT_EQ(pointers({{"equipment_override", "yes"}}),
            std::vector<std::string>{"/metadata/equipment_override"});
}

}  // namespace
}  // namespace calbench::sequences::test
