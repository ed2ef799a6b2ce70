#pragma once
// The mfdc command line: each subcommand registers its options on the CLI11 app and returns the
// function that runs it. Errors surface as exceptions (InputError, NumericalError) and become a
// one-line message and exit code 1 in main.

#include <CLI/CLI.hpp>
#include <functional>

namespace mfdc::cli {

using Command = std::function<int()>;

Command AddSimulateCommand(CLI::App& app);
Command AddIdentifyCommand(CLI::App& app);
Command AddValidateCommand(CLI::App& app);
Command AddPaperCommand(CLI::App& app);
Command AddScenarioCommand(CLI::App& app);
Command AddControlCommand(CLI::App& app);
Command AddDesignCommand(CLI::App& app);
Command AddShowCommand(CLI::App& app);
Command AddPredictCommand(CLI::App& app);
Command AddBatchCommand(CLI::App& app);
Command AddNetworkIdentifyCommand(CLI::App& app);

}  // namespace mfdc::cli
