// Every public header of calbench_instruments in one translation unit: names must not clash
// (the bench config's MeterConfig and the driver's Meter34401AConfig live side by side), and
// no header may need Asio or libmodbus.
#include <gtest/gtest.h>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/line_transport.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/modbus_link.hpp"
#include "calbench/instruments/modbus_stage.hpp"
#include "calbench/instruments/register_map.hpp"
#include "calbench/instruments/scpi_session.hpp"
#include "calbench/instruments/uri.hpp"
#include "calbench/instruments/wire_log.hpp"

#ifdef BOOST_ASIO_VERSION
#error "a public instruments header pulled in Boost.Asio"
#endif
#ifdef LIBMODBUS_VERSION_STRING
#error "a public instruments header pulled in libmodbus"
#endif

TEST(InstrumentHeaders, AllTogether) {
  calbench::instruments::Meter34401AConfig driver_config;
  calbench::instruments::MeterConfig bench_meter;
  EXPECT_EQ(driver_config.sample_count, 1u);
  EXPECT_TRUE(bench_meter.name.empty());
}
