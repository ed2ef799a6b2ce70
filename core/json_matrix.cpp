#include "core/json_matrix.h"

#include <fmt/format.h>

#include <cmath>

#include "core/error.h"

namespace mfdc {

Eigen::MatrixXd MatrixFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.empty() || !j[0].is_array()) {
    throw InputError(fmt::format("{}: expected a matrix as a list of rows, e.g. [[1, 0], [0, 1]]", where));
  }
  const size_t rows = j.size(), cols = j[0].size();
  Eigen::MatrixXd m(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  for (size_t r = 0; r < rows; ++r) {
    if (!j[r].is_array() || j[r].size() != cols) {
      throw InputError(fmt::format("{}: row {} has {} entries, expected {}", where, r, j[r].size(), cols));
    }
    for (size_t c = 0; c < cols; ++c) {
      if (!j[r][c].is_number() || !std::isfinite(j[r][c].get<double>())) {
        throw InputError(fmt::format("{}[{}][{}]: expected a finite number", where, r, c));
      }
      m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = j[r][c].get<double>();
    }
  }
  return m;
}

nlohmann::json MatrixToJson(const Eigen::Ref<const Eigen::MatrixXd>& m) {
  nlohmann::json j = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c) + 0.0);  // + 0: no "-0"
    j.push_back(row);
  }
  return j;
}

}  // namespace mfdc
