#pragma once
// The options of every command's --help, grouped by purpose (input, library, smoothing,
// formulation, optimizer, refinement, design, graph, simulation, output, parallel) from one table
// (cli/help_groups.cpp), so commands that share options show them under the same heading.

#include <CLI/CLI.hpp>

namespace mfdc::cli {

/// Puts each option of each subcommand of `app` that is still in CLI11's default group into the
/// group the table gives it (per command first, then by name alone); options the table lacks go
/// to "Other" (a test keeps that group empty). Options placed elsewhere already (hidden ones, MPI's)
/// are left alone.
void GroupOptionsByPurpose(CLI::App& app);

}  // namespace mfdc::cli
