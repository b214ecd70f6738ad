// SPDX-License-Identifier: Apache-2.0
// The farm: one dfxtool command run as many tasks — frames, manifest rows and
// tiles — on Slurm (a job array and a dependent merge job) or locally with N
// worker processes, with logs per task, retries and resume (docs/design.md,
// "Farm").
//
//   dfxtool --farm slurm|local [-j N] [--tiles N] [--farmdir DIR] [--retries N]
//           [--wait] [--farm-cpus N] [--farm-sbatch 'ARGS'] [--farm-exe PATH]
//           <an ordinary dfxtool command with --frames RANGE or --manifest FILE>
//
// Internal entry points (what the jobs run):
//   dfxtool --farm-task DIR INDEX ATTEMPT    one task of the plan in DIR
//   dfxtool --farm-finish DIR ATTEMPT        retry what failed, else merge
#pragma once

#include <string>
#include <vector>

namespace dfx::tool {

/// True when `args` hold a farm option (--farm, --farm-task, --farm-finish).
bool is_farm_command(const std::vector<std::string>& args);

/// Run the farm command `args` (argv[0] excluded). Returns the exit code.
int farm_main(const std::vector<std::string>& args);

/// The farm's section of dfxtool --help.
void print_farm_help();

} // namespace dfx::tool
