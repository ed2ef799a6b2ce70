// Matrices as JSON rows (core/json_matrix.h).
#include "core/json_matrix.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.h"

namespace mfdc {
namespace {

std::string Refusal(const nlohmann::json& j) {
  try {
    MatrixFromJson(j, "s.json: agents[0].A");
  } catch (const InputError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(JsonMatrix, RoundTripsAndWritesNoNegativeZero) {
  const Eigen::MatrixXd M = (Eigen::MatrixXd(2, 3) << 1.5, -0.0, 1e-300, -2, 3e10, 0.1).finished();
  const nlohmann::json j = MatrixToJson(M);
  EXPECT_EQ(j.dump(), "[[1.5,0.0,1e-300],[-2.0,30000000000.0,0.1]]");
  EXPECT_EQ(MatrixFromJson(j, "m"), M);
  EXPECT_FALSE(std::signbit(MatrixFromJson(j, "m")(0, 1)));
}

TEST(JsonMatrix, RefusesWhatIsNotAMatrixNamingTheEntry) {
  EXPECT_EQ(Refusal(nlohmann::json::parse("[1, 2]")),
            "s.json: agents[0].A: expected a matrix as a list of rows, e.g. [[1, 0], [0, 1]]");
  EXPECT_EQ(Refusal(nlohmann::json::parse("[]")),
            "s.json: agents[0].A: expected a matrix as a list of rows, e.g. [[1, 0], [0, 1]]");
  EXPECT_EQ(Refusal(nlohmann::json::parse("[[1, 2], [3]]")), "s.json: agents[0].A: row 1 has 1 entries, expected 2");
  EXPECT_EQ(Refusal(nlohmann::json::parse("[[1, 2], [3, \"4\"]]")), "s.json: agents[0].A[1][1]: expected a finite number");
  EXPECT_EQ(Refusal(nlohmann::json::parse("[[1, 2], [3, null]]")), "s.json: agents[0].A[1][1]: expected a finite number");
  nlohmann::json huge = nlohmann::json::parse("[[1]]");
  huge[0][0] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(Refusal(huge), "s.json: agents[0].A[0][0]: expected a finite number");
}

}  // namespace
}  // namespace mfdc
