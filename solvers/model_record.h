#pragma once
// A model's record of its identification (docs/formats.md#model-json): SparseModel::fit, what the
// fit found, and SparseModel::options, the options as they were resolved. The stages of the
// pipeline (solvers/sindy.h) return typed summaries; this is the one place where they become JSON.

#include "core/sparse_model.h"
#include "solvers/sindy.h"

namespace mfdc {

/// Replaces model->fit and model->options by the record of `summary` under `options`, the options
/// as resolved (the window and derivative chosen, the input hold picked). The model's kind and
/// coefficients must be final: per-term records (standard errors, the ensemble's statistics) name
/// its active terms.
void RecordIdentification(const IdentifyOptions& options, const IdentifySummary& summary, SparseModel* model);

}  // namespace mfdc
