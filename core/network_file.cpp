#include "core/network_file.h"

#include <fmt/format.h>

#include "core/error.h"
#include "core/json_input.h"
#include "core/json_matrix.h"

namespace mfdc {

NetworkFile NetworkFileFromJson(const nlohmann::json& j, const std::string& source) {
  const std::string top = source + ":";
  if (!j.is_object()) throw InputError(fmt::format("{}: expected a JSON object, found {}", source, Found(j)));
  NetworkFile file;
  if (j.contains("inner_coupling")) {
    const auto& jc = j["inner_coupling"];
    const std::string where = Member(top, "inner_coupling");
    // One matrix is a list of rows of numbers; a list per agent holds matrices (or nulls).
    const bool per_agent =
        jc.is_array() && !jc.empty() && (jc[0].is_null() || (jc[0].is_array() && !jc[0].empty() && jc[0][0].is_array()));
    if (per_agent) {
      for (size_t i = 0; i < jc.size(); ++i) {
        const std::string at = fmt::format("{}[{}]", where, i);
        if (jc[i].is_null()) {
          file.inner_coupling.emplace_back();
          continue;
        }
        file.inner_coupling.push_back(MatrixFromJson(jc[i], at));
      }
    } else {
      file.inner_coupling.push_back(MatrixFromJson(jc, where));
    }
  }
  if (j.contains("true_dynamics")) {
    const auto& jt = j["true_dynamics"];
    const std::string where = Member(top, "true_dynamics");
    if (!jt.is_array()) throw InputError(fmt::format("{}: expected a list of agents, found {}", where, Found(jt)));
    for (size_t i = 0; i < jt.size(); ++i) {
      const std::string at = fmt::format("{}[{}]", where, i);
      if (jt[i].is_null()) {
        file.true_dynamics.emplace_back();
        continue;
      }
      RequireObject(jt[i], at);
      if (!jt[i].contains("A") || !jt[i].contains("B")) {
        throw InputError(fmt::format("{}: expected 'A' and 'B', found {}", at, Found(jt[i])));
      }
      NetworkFile::Linear agent{MatrixFromJson(jt[i]["A"], at + ".A"), MatrixFromJson(jt[i]["B"], at + ".B")};
      if (agent.A.rows() != agent.A.cols() || agent.B.rows() != agent.A.rows()) {
        throw InputError(fmt::format("{}: expected A n x n and B n x k, found {}x{} and {}x{}", at, agent.A.rows(),
                                     agent.A.cols(), agent.B.rows(), agent.B.cols()));
      }
      file.true_dynamics.emplace_back(std::move(agent));
    }
  }
  return file;
}

}  // namespace mfdc
