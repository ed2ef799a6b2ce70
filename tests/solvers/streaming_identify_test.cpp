// Identification a block at a time against identification from memory: the same model to 1e-9
// whatever the blocks (cuts on, next to and a window away from input jumps), the same model as an
// independent whole-segment computation of Section II, and memory that does not grow with the log.
#include "solvers/streaming_identify.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "tests/test_support.h"
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "core/candidate_library.h"
#include "core/csv_log.h"
#include "core/error.h"
#include "core/input_jumps.h"
#include "core/savitzky_golay.h"
#include "core/scenario.h"
#include "solvers/experiment_logs.h"
#include "solvers/stlsq.h"

namespace mfdc {
namespace {

using test::AgentData;

Scenario SmallScenario() { return Scenario::Load(std::string(MFDC_TEST_DATA_DIR) + "/small_scenario.json"); }


Eigen::VectorXd MaxAbs(const Eigen::MatrixXd& U) {
  Eigen::VectorXd v(U.cols());
  for (Eigen::Index c = 0; c < U.cols(); ++c) v[c] = U.col(c).cwiseAbs().maxCoeff();
  return v;
}

// Feeds the data to an IdentificationStream in blocks ending at the given cuts.
bool IdentifyInBlocks(const IdentifyOptions& o, const IdentificationData& d, std::vector<Eigen::Index> cuts,
                      SparseModel* model, IdentifySummary* summary, Eigen::Index* held = nullptr) {
  IdentificationStream stream(o, d.source, d.h, d.states, d.inputs, MaxAbs(d.U));
  cuts.push_back(d.X.rows());
  std::sort(cuts.begin(), cuts.end());
  Eigen::Index at = 0;
  for (Eigen::Index cut : cuts) {
    if (cut <= at || cut > d.X.rows()) continue;
    stream.Append(d.X.middleRows(at, cut - at), d.U.middleRows(at, cut - at));
    at = cut;
  }
  const bool ok = stream.Finish(model, summary);
  if (held) *held = stream.max_held_samples();
  return ok;
}

double MaxCoefficientDifference(const SparseModel& a, const SparseModel& b) {
  EXPECT_EQ(a.library().Names(), b.library().Names());
  return (a.coefficients() - b.coefficients()).cwiseAbs().maxCoeff();
}

// Section II computed directly, segment by segment, with every row held: jumps, whole-segment
// smoothing and differences, the dense library, Algorithm 1 with the dense backend.
Eigen::MatrixXd WholeSegmentReference(const IdentifyOptions& o, const IdentificationData& d) {
  const bool dynamics = o.target == RegressionTarget::kStateDerivatives;
  const Eigen::Index m = d.X.rows(), n = d.X.cols();
  std::vector<Eigen::Index> starts{0};
  if (dynamics && o.split_at_input_jumps) {
    for (Eigen::Index j : FindInputJumps(d.U, o.jump_ratio)) starts.push_back(j);
  }
  starts.push_back(m);  // sentinel
  const Eigen::Index needed = std::max(o.sg_window, 3);
  Eigen::MatrixXd xs(0, n), us(0, d.U.cols()), ys(0, dynamics ? n : d.U.cols());
  for (size_t s = 0; s + 1 < starts.size(); ++s) {
    const bool last = s + 2 == starts.size();
    const Eigen::Index b = starts[s], e = last ? m - 1 : starts[s + 1], len = e - b + 1;
    if (len < needed) continue;
    const Eigen::Index rows = last ? len : len - 1;
    Eigen::MatrixXd sx(rows, n), sy(rows, ys.cols());
    for (Eigen::Index c = 0; c < n; ++c) {
      const Eigen::VectorXd raw = d.X.col(c).segment(b, len);
      const Eigen::VectorXd xf = o.sg_window > 1 ? SavitzkyGolayFilter(o.sg_window, o.sg_order).Apply(raw, d.h) : raw;
      sx.col(c) = xf.head(rows);
      if (!dynamics) continue;
      const Eigen::VectorXd dx = o.derivative == DerivativeMethod::kSavitzkyGolay
                                     ? SavitzkyGolayFilter(o.sg_window, o.sg_order, 1).Apply(raw, d.h)
                                     : CentralDifference(xf, d.h);
      sy.col(c) = dx.head(rows);
    }
    if (!dynamics) sy = d.U.middleRows(b, rows);
    Eigen::MatrixXd gx(xs.rows() + rows, n), gu(us.rows() + rows, us.cols()), gy(ys.rows() + rows, ys.cols());
    gx << xs, sx;
    gu << us, d.U.middleRows(b, rows);
    gy << ys, sy;
    xs.swap(gx);
    us.swap(gu);
    ys.swap(gy);
  }
  const CandidateLibrary library =
      CandidateLibrary::FromSpec(o.library, d.states, dynamics ? d.inputs : std::vector<std::string>{});
  const Eigen::MatrixXd theta = library.EvaluateDense(xs, dynamics ? us : Eigen::MatrixXd(xs.rows(), 0));
  StlsqOptions stlsq = o.stlsq;
  stlsq.backend = LeastSquaresBackend::kDense;
  Eigen::MatrixXd gamma;
  StlsqSummary summary;
  EXPECT_TRUE(Stlsq(stlsq, theta, ys, &gamma, &summary));
  return gamma;
}

struct Variant {
  std::string name;
  IdentifyOptions options;
};

std::vector<Variant> Variants() {
  std::vector<Variant> v;
  v.push_back({"default", {}});
  IdentifyOptions wide;
  wide.sg_window = 41;
  v.push_back({"sg-window 41", wide});
  IdentifyOptions none;
  none.sg_window = 1;
  v.push_back({"no smoothing", none});
  IdentifyOptions savgol;
  savgol.sg_window = 21;
  savgol.derivative = DerivativeMethod::kSavitzkyGolay;
  v.push_back({"savgol derivative", savgol});
  IdentifyOptions straddle;
  straddle.split_at_input_jumps = false;
  v.push_back({"no split", straddle});
  IdentifyOptions law;
  law.target = RegressionTarget::kInputs;
  law.library = "const,poly:1";
  v.push_back({"feedback law", law});
  return v;
}

// Block cuts on, next to, and a window away from every input jump, plus a regular grid of small
// blocks.
std::vector<Eigen::Index> CutsAroundJumps(const IdentificationData& d, int half_width, Eigen::Index every) {
  std::set<Eigen::Index> cuts;
  for (Eigen::Index j : FindInputJumps(d.U)) {
    for (Eigen::Index delta : {-half_width - 2, -half_width - 1, -2, -1, 0, 1, 2, half_width, half_width + 1,
                               half_width + 2})
      cuts.insert(j + delta);
  }
  for (Eigen::Index c = every; c < d.X.rows(); c += every) cuts.insert(c);
  return {cuts.begin(), cuts.end()};
}

TEST(IdentificationStream, BlocksAroundInputJumpsGiveTheInMemoryModelAndTheWholeSegmentOne) {
  const Scenario sc = SmallScenario();
  const IdentificationData d = AgentData(sc, 0, 12001);  // jumps every 0.25 s, then a sinusoid
  ASSERT_GT(FindInputJumps(d.U).size(), 30u);
  for (const Variant& v : Variants()) {
    SCOPED_TRACE(v.name);
    SparseModel memory;
    IdentifySummary ms;
    ASSERT_TRUE(Identify(v.options, d, &memory, &ms)) << ms.message;
    EXPECT_LE((memory.coefficients() - WholeSegmentReference(v.options, d)).cwiseAbs().maxCoeff(), 1e-9);
    for (Eigen::Index every : {Eigen::Index{1}, Eigen::Index{7}, Eigen::Index{97}, Eigen::Index{5000}}) {
      SCOPED_TRACE(fmt::format("blocks of {}", every));
      const std::vector<Eigen::Index> cuts =
          every == 1 ? std::vector<Eigen::Index>{} : CutsAroundJumps(d, v.options.sg_window / 2, every);
      SparseModel streamed;
      IdentifySummary ss;
      if (every == 1) {  // one sample at a time
        IdentificationStream stream(v.options, d.source, d.h, d.states, d.inputs, MaxAbs(d.U));
        for (Eigen::Index r = 0; r < d.X.rows(); ++r) stream.Append(d.X.middleRows(r, 1), d.U.middleRows(r, 1));
        ASSERT_TRUE(stream.Finish(&streamed, &ss)) << ss.message;
      } else {
        ASSERT_TRUE(IdentifyInBlocks(v.options, d, cuts, &streamed, &ss)) << ss.message;
      }
      EXPECT_LE(MaxCoefficientDifference(streamed, memory), 1e-9);
      EXPECT_EQ(ss.rows_used, ms.rows_used);
      EXPECT_EQ(ss.segments, ms.segments);
      EXPECT_EQ(ss.segments_too_short, ms.segments_too_short);
      EXPECT_EQ(ss.input_jumps, ms.input_jumps);
      EXPECT_EQ(ss.samples, ms.samples);
    }
  }
}

// Segments shorter than the window are skipped alike, and a log made only of them is refused
// with the same message.
TEST(IdentificationStream, ShortSegmentsAndTheirRefusalAsInMemory) {
  const Scenario sc = SmallScenario();
  IdentificationData d = AgentData(sc, 1, 6001);
  IdentifyOptions o;
  o.sg_window = 101;  // longer than some stretches between jumps once these are added
  for (Eigen::Index r = 1000; r < 1300; ++r) d.U(r, 0) = (r / 40) % 2 ? 0.9 : -0.7;
  SparseModel a, b;
  IdentifySummary sa, sb;
  ASSERT_TRUE(Identify(o, d, &a, &sa)) << sa.message;
  ASSERT_TRUE(IdentifyInBlocks(o, d, CutsAroundJumps(d, 50, 333), &b, &sb)) << sb.message;
  EXPECT_GT(sa.segments_too_short, 3);
  EXPECT_EQ(sb.segments_too_short, sa.segments_too_short);
  EXPECT_LE(MaxCoefficientDifference(a, b), 1e-9);

  for (Eigen::Index r = 0; r < d.U.rows(); ++r) d.U(r, 0) = (r / 40) % 2 ? 0.9 : -0.7;
  std::string memory_error, stream_error;
  try {
    Identify(o, d, &a, &sa);
  } catch (const InputError& e) {
    memory_error = e.what();
  }
  try {
    IdentifyInBlocks(o, d, {17, 500, 4000}, &b, &sb);
  } catch (const InputError& e) {
    stream_error = e.what();
  }
  EXPECT_NE(memory_error.find("no stretch between input jumps"), std::string::npos) << memory_error;
  EXPECT_EQ(stream_error, memory_error);
}

// The samples held at once depend on the block and the window, not on the data's length: one
// long smooth segment (a sinusoid) is the hardest case.
TEST(IdentificationStream, HeldSamplesDoNotGrowWithTheData) {
  Scenario sc = SmallScenario();
  InputSegment sine;
  sine.type = InputSegment::Type::kSinusoid;
  sine.t_end = 1000;
  sine.frequency = 0.3;
  sc.inputs = InputSchedule({sine});
  std::vector<Eigen::Index> held;
  for (double duration : {10.0, 40.0}) {
    sc.duration = duration;
    const IdentificationData d = AgentData(sc, 0);
    std::vector<Eigen::Index> cuts;
    for (Eigen::Index c = 500; c < d.X.rows(); c += 500) cuts.push_back(c);
    SparseModel streamed, memory;
    IdentifySummary ss, ms;
    Eigen::Index h = 0;
    ASSERT_TRUE(IdentifyInBlocks(IdentifyOptions{}, d, cuts, &streamed, &ss, &h)) << ss.message;
    ASSERT_TRUE(Identify(IdentifyOptions{}, d, &memory, &ms));
    EXPECT_LE(MaxCoefficientDifference(streamed, memory), 1e-9);
    EXPECT_EQ(ss.segments, 1);
    held.push_back(h);
  }
  EXPECT_EQ(held[0], held[1]);
  EXPECT_LE(held[1], 500 + 3 * 11);
}

class StreamingCsv : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           fmt::format("mfdc_stream_{}_{}", ::testing::UnitTest::GetInstance()->current_test_info()->name(), ::getpid());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  std::string File(const std::string& name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

// The logs at `paths` identified in blocks of 3,000 bytes (about 50 rows) against Identify on
// memory_data: the same model to 1e-9, the same samples, rows, segments and sample time.
StreamingStats ExpectStreamedAsInMemory(const ExperimentData& memory_data, const std::vector<std::string>& paths,
                                        const CsvReadOptions& csv, double t_end, SparseModel* streamed) {
  SparseModel memory;
  IdentifySummary ms, ss;
  StreamingStats stats;
  EXPECT_TRUE(Identify(IdentifyOptions{}, memory_data.data, &memory, &ms)) << ms.message;
  CsvBlockOptions blocks;
  blocks.block_bytes = 3000;
  if (!IdentifyCsvLogStreaming(IdentifyOptions{}, paths, csv, {{}, {}, true, t_end}, blocks, streamed, &ss, &stats)) {
    ADD_FAILURE() << ss.message;
    return stats;
  }
  EXPECT_LE(MaxCoefficientDifference(*streamed, memory), 1e-9);
  EXPECT_EQ(ss.samples, memory_data.data.X.rows());
  EXPECT_EQ(ss.rows_used, ms.rows_used);
  EXPECT_EQ(ss.segments, ms.segments);
  EXPECT_EQ(streamed->fit["sample_time"], memory.fit["sample_time"]);
  return stats;
}

TEST_F(StreamingCsv, LogInManyBlocksGivesTheInMemoryModelWithATEndCut) {
  const Scenario sc = SmallScenario();
  const int agent = 2;
  const std::string file = File("osc.csv");
  WriteCsvLog(file, AgentLogColumns(sc.agents[agent]), SimulateAgent(sc, agent));
  for (double t_end : {0.0, 9.873, 14.2}) {
    SCOPED_TRACE(fmt::format("t_end {}", t_end));
    const Log log = ReadCsvLog(file);
    const IdentificationData d = SelectIdentificationData(log, {}, {}, true, t_end);
    SparseModel memory, streamed;
    IdentifySummary ms, ss;
    ASSERT_TRUE(Identify(IdentifyOptions{}, d, &memory, &ms)) << ms.message;
    CsvBlockOptions blocks;
    blocks.block_bytes = 3000;  // about 50 rows: hundreds of blocks
    StreamingStats stats;
    ASSERT_TRUE(IdentifyCsvLogStreaming(IdentifyOptions{}, file, {}, {{}, {}, true, t_end}, blocks, &streamed, &ss, &stats))
        << ss.message;
    EXPECT_GT(stats.blocks, 200);
    EXPECT_EQ(stats.passes, 2);
    EXPECT_LE(MaxCoefficientDifference(streamed, memory), 1e-9);
    EXPECT_EQ(ss.samples, d.X.rows());
    EXPECT_EQ(ss.rows_used, ms.rows_used);
    EXPECT_EQ(ss.segments, ms.segments);
    EXPECT_EQ(ss.input_jumps, ms.input_jumps);
    EXPECT_EQ(streamed.fit["sample_time"], memory.fit["sample_time"]);
    EXPECT_EQ(streamed.states(), memory.states());
  }
}

TEST_F(StreamingCsv, GapsCutTheLogInBlocksAsInMemory) {
  const Scenario sc = SmallScenario();
  const Eigen::MatrixXd all = SimulateAgent(sc, 1);
  // Two stretches of the log dropped (a logger that stopped twice).
  std::vector<Eigen::Index> kept;
  for (Eigen::Index i = 0; i < all.rows(); ++i)
    if ((i < 3000 || i >= 3050) && (i < 7000 || i >= 7004)) kept.push_back(i);
  Eigen::MatrixXd gapped(static_cast<Eigen::Index>(kept.size()), all.cols());
  for (std::size_t r = 0; r < kept.size(); ++r) gapped.row(static_cast<Eigen::Index>(r)) = all.row(kept[r]);
  const std::string file = File("gapped.csv");
  WriteCsvLog(file, AgentLogColumns(sc.agents[1]), gapped);
  CsvReadOptions csv;
  csv.irregular_time = true;
  const ExperimentData memory_data = GatherExperimentLogs({ReadCsvLog(file, csv)}, {}, {}, true);
  ASSERT_EQ(memory_data.gaps, 2);
  SparseModel streamed;
  EXPECT_EQ(ExpectStreamedAsInMemory(memory_data, {file}, csv, 0, &streamed).gaps, 2);
  // Without irregular time the first gap is refused, as the whole-file reader refuses it.
  IdentifySummary ss;
  EXPECT_THROW(IdentifyCsvLogStreaming(IdentifyOptions{}, file, {}, {{}, {}, true, 0}, {}, &streamed, &ss), InputError);
}

TEST_F(StreamingCsv, SeveralLogsOfOneAgentGiveTheInMemoryModel) {
  const Scenario sc = SmallScenario();
  const Eigen::MatrixXd all = SimulateAgent(sc, 1);
  const std::vector<std::string> names = AgentLogColumns(sc.agents[1]);
  // Two experiments: the first 6,000 samples, and the rest with its columns in reverse order and
  // a stretch dropped (a gap).
  const std::string a = File("a.csv"), b = File("b.csv");
  WriteCsvLog(a, names, all.topRows(6000));
  std::vector<Eigen::Index> kept;
  for (Eigen::Index i = 6000; i < all.rows(); ++i)
    if (i < 8000 || i >= 8040) kept.push_back(i);
  Eigen::MatrixXd second(static_cast<Eigen::Index>(kept.size()), all.cols());
  for (std::size_t r = 0; r < kept.size(); ++r) second.row(static_cast<Eigen::Index>(r)) = all.row(kept[r]).reverse();
  WriteCsvLog(b, std::vector<std::string>(names.rbegin(), names.rend()), second);
  CsvReadOptions csv;
  csv.irregular_time = true;
  const double t_cut = all(9000, 0);
  for (double t_end : {0.0, t_cut}) {
    SCOPED_TRACE(fmt::format("t_end {}", t_end));
    const ExperimentData memory_data =
        GatherExperimentLogs({ReadCsvLog(a, csv), ReadCsvLog(b, csv)}, {}, {}, true, t_end);
    SparseModel streamed;
    const StreamingStats stats = ExpectStreamedAsInMemory(memory_data, {a, b}, csv, t_end, &streamed);
    EXPECT_EQ(stats.logs, 2);
    EXPECT_EQ(stats.gaps, 1);
    EXPECT_EQ(stats.stretches, 3);
    EXPECT_EQ(stats.stretches, static_cast<Eigen::Index>(memory_data.data.stretch_starts.size()) + 1);
    // The second log's columns were matched by name: the true coefficients come back.
    EXPECT_NEAR(streamed.coefficients()(streamed.library().IndexOf("x2"), 0), sc.agents[1].dynamics.A(0, 1), 1e-3);
  }
  // A later log on another grid, or without a column of the first, is refused naming it.
  Eigen::MatrixXd slower = all.topRows(3000);
  slower.col(0) *= 1.01;
  const std::string c = File("c.csv"), d = File("d.csv");
  WriteCsvLog(c, names, slower);
  WriteCsvLog(d, std::vector<std::string>(names.begin(), names.end() - 1), all.topRows(3000).leftCols(all.cols() - 1));
  SparseModel m;
  IdentifySummary sum;
  const std::string other_grid = test::InputRefusal(
      [&] { IdentifyCsvLogStreaming(IdentifyOptions{}, std::vector<std::string>{a, c}, csv, {}, {}, &m, &sum); });
  EXPECT_EQ(other_grid.rfind(c + ": sample time", 0), 0u) << other_grid;
  EXPECT_NE(other_grid.find("CsvReadOptions::time_step_tolerance"), std::string::npos) << other_grid;
  const std::string missing = test::InputRefusal(
      [&] { IdentifyCsvLogStreaming(IdentifyOptions{}, std::vector<std::string>{a, d}, csv, {}, {}, &m, &sum); });
  EXPECT_EQ(missing.rfind(d + ": no column '" + names.back() + "'", 0), 0u) << missing;
}

TEST_F(StreamingCsv, RefusesAsTheInMemoryPathDoes) {
  const Scenario sc = SmallScenario();
  const std::string file = File("osc.csv");
  WriteCsvLog(file, AgentLogColumns(sc.agents[0]), SimulateAgent(sc, 0).topRows(400));
  auto memory_error = [&](const std::string& path, const LogSelection& s, const IdentifyOptions& o) {
    try {
      const Log log = ReadCsvLog(path);
      SparseModel m;
      IdentifySummary sum;
      Identify(o, SelectIdentificationData(log, s.states, s.inputs, s.default_inputs, s.t_end), &m, &sum);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  auto stream_error = [&](const std::string& path, const LogSelection& s, const IdentifyOptions& o) {
    try {
      SparseModel m;
      IdentifySummary sum;
      CsvBlockOptions blocks;
      blocks.block_bytes = 1000;
      IdentifyCsvLogStreaming(o, path, {}, s, blocks, &m, &sum);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  IdentifyOptions wide;
  wide.sg_window = 1001;
  const std::vector<std::pair<LogSelection, IdentifyOptions>> cases = {
      {LogSelection{{"x1", "x9"}, {}, true, 0}, IdentifyOptions{}},  // missing column
      {LogSelection{{"t"}, {}, true, 0}, IdentifyOptions{}},         // the time as a state
      {LogSelection{{}, {}, true, 0.005}, IdentifyOptions{}},        // too few samples under t_end
      {LogSelection{}, wide},                                        // fewer samples than the window
  };
  for (const auto& [selection, options] : cases) {
    const std::string expected = memory_error(file, selection, options);
    EXPECT_NE(expected, "no error");
    EXPECT_EQ(stream_error(file, selection, options), expected);
  }
  IdentifyOptions dense;
  dense.stlsq.backend = LeastSquaresBackend::kDense;
  EXPECT_NE(stream_error(file, {}, dense).find("StlsqOptions::backend dense"), std::string::npos);
}

// A wide log (25 states and an input: 3,302 paper-library terms for 201 rows) is refused after
// the first pass, as the in-memory path refuses it before smoothing: streaming every row of the
// library into the factor first took 34 s in the mutation campaign.
TEST_F(StreamingCsv, WideLogIsRefusedAfterTheFirstPass) {
  const std::string file = File("wide.csv");
  {
    std::ofstream out(file);
    out << "t";
    for (int c = 1; c <= 25; ++c) out << ",x" << c;
    out << ",u\n";
    for (int r = 0; r <= 200; ++r) {
      out << r * 0.05;
      for (int c = 1; c <= 25; ++c) out << "," << std::sin(0.01 * r * c);
      out << "," << (r / 10) % 3 << "\n";
    }
  }
  const Log log = ReadCsvLog(file);
  SparseModel memory, streamed;
  IdentifySummary ms, ss;
  EXPECT_FALSE(Identify(IdentifyOptions{}, SelectIdentificationData(log, {}, {}, true, 0), &memory, &ms));
  StreamingStats stats;
  EXPECT_FALSE(IdentifyCsvLogStreaming(IdentifyOptions{}, file, {}, {}, {}, &streamed, &ss, &stats));
  EXPECT_EQ(ss.message, ms.message);
  EXPECT_NE(ss.message.find("only 201 usable samples for 3302 library terms"), std::string::npos) << ss.message;
  EXPECT_EQ(stats.passes, 1);
}

}  // namespace
}  // namespace mfdc
