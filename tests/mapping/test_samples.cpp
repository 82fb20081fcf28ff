// Pass records and the (x, x_next[, state]) CSV reader.
#include <gtest/gtest.h>

#include <sstream>
#include <string>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/samples.hpp"

using namespace jamix::mapping;

namespace {
std::vector<MapSample> read(const std::string& text) {
  std::istringstream in(text);
  return read_samples_csv(in, "test.csv");
}

// The message of the InputError that `text` raises ("" when none is raised).
std::string error_of(const std::string& text) {
  try {
    read(text);
  } catch (const jamix::InputError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(SamplesCsv, ReadsColumnsInAnyOrderAndIgnoresOthers) {
  const auto s = read("# comment line\nstate, id ,x_next,x\n3,7,0.25,1.5\n\n0,8,-2e-3,+4\n");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].x, 1.5);
  EXPECT_EQ(s[0].x_next, 0.25);
  EXPECT_EQ(s[0].state, 3u);
  EXPECT_EQ(s[1].x, 4.0);
  EXPECT_EQ(s[1].x_next, -2e-3);
  EXPECT_EQ(s[1].state, 0u);
}

TEST(SamplesCsv, StateIsOptionalAndDefaultsToZero) {
  const auto s = read("x,x_next\r\n0.1,0.2\r\n");  // CRLF line ends too
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].state, 0u);
  EXPECT_EQ(s[0].x_next, 0.2);
}

TEST(SamplesCsv, MissingColumnNamesIt) {
  const std::string msg = error_of("x,y\n0.1,0.2\n");
  EXPECT_NE(msg.find("missing column `x_next`"), std::string::npos) << msg;
  EXPECT_NE(error_of("x_next\n0.2\n").find("missing column `x`"), std::string::npos);
}

TEST(SamplesCsv, NonNumberNamesLineAndColumn) {
  const std::string msg = error_of("x,x_next\n0.1,0.2\n0.3,abc\n");
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("`x_next`"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'abc'"), std::string::npos) << msg;
  EXPECT_NE(error_of("x,x_next\nnan,0.2\n").find("not a finite number"), std::string::npos);
  EXPECT_NE(error_of("x,x_next\n1.0x,0.2\n").find("not a finite number"), std::string::npos);
  EXPECT_NE(error_of("x,x_next\n,0.2\n").find("not a finite number"), std::string::npos);
}

TEST(SamplesCsv, BadStateIsRejected) {
  EXPECT_NE(error_of("x,x_next,state\n0.1,0.2,-1\n").find("`state`"), std::string::npos);
  EXPECT_NE(error_of("x,x_next,state\n0.1,0.2,1.5\n").find("non-negative integer"), std::string::npos);
}

TEST(SamplesCsv, EmptyFileHeaderOnlyAndWrongFieldCount) {
  EXPECT_NE(error_of("").find("empty file"), std::string::npos);
  EXPECT_NE(error_of("\n# only a comment\n").find("empty file"), std::string::npos);
  EXPECT_NE(error_of("x,x_next\n").find("no samples"), std::string::npos);
  const std::string msg = error_of("x,x_next\n0.1,0.2,0.3\n");
  EXPECT_NE(msg.find("3 fields"), std::string::npos) << msg;
}

TEST(SamplesCsv, MissingFileIsAnInputError) {
  EXPECT_THROW(read_samples_csv_file("/nonexistent/dir/samples.csv"), jamix::InputError);
}

TEST(PassRecords, SamplesAreOrderedByGrainThenTimeAndChain) {
  // Grain 2's passes listed out of order, grain 1 in between.
  std::vector<PassRecord> passes = {
      {2, 0, 5.0, 7.0, 10.0, 12.0, 0},  // second pass of grain 2
      {1, 1, 3.0, 4.0, 0.0, 1.0, 2},
      {2, 0, 1.0, 5.0, 0.0, 3.0, 1},  // first pass of grain 2
  };
  const auto s = samples_from_passes(passes);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].x, 3.0);
  EXPECT_EQ(s[0].state, 2u);
  EXPECT_EQ(s[1].x, 1.0);
  EXPECT_EQ(s[1].x_next, 5.0);
  EXPECT_EQ(s[2].x, 5.0);
  EXPECT_FALSE(is_chained(s[0], s[1]));  // different grains
  EXPECT_TRUE(is_chained(s[1], s[2]));   // grain 2 re-enters where it left
}

TEST(PassRecords, ExitBeforeEntryIsRejected) {
  std::vector<PassRecord> passes = {{1, 0, 1.0, 2.0, 5.0, 4.0, 0}};
  EXPECT_THROW(samples_from_passes(passes), jamix::InputError);
}

TEST(Samples, DomainCheckNamesTheSample) {
  std::vector<MapSample> s = {{0.5, 0.5, 0}, {0.5, 1.5, 0}};
  try {
    check_samples_in_domain(s, 0.0, 1.0);
    FAIL() << "a sample outside [0, 1] must be rejected";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sample 1"), std::string::npos) << e.what();
  }
}
