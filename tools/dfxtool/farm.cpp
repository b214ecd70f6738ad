// SPDX-License-Identifier: Apache-2.0
// The farm (farm.h): a plan of tasks written to a folder, run by Slurm or by
// local worker processes, checked, retried and merged.
//
// The plan (DIR/plan.json) lists every task — one frame or manifest row, one
// tile — as the dfxtool arguments it runs and the files it writes. A task is
// complete when all its files exist: dfxtool renames its outputs into place
// only when the whole command succeeded (core/src/output_commit.cpp), so a
// killed task leaves no file that looks done, and a resume skips exactly the
// finished work. With tiles, each task writes its images as float EXR parts
// (DIR/parts/<frame>/o<k>.t<i>.exr) and the merge joins them with --mergetiles
// and writes the outputs the command names, with its own -o modifiers, -d and
// --compression, so the result is the single run's bit for bit.
#include "farm.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <OpenImageIO/strutil.h>

#include <dfx/param_table.h>
#include <dfx/tiles.h>

#include "dfxtool.h"
#include "frames.h"

extern char** environ;

namespace dfx::tool {

namespace fs = std::filesystem;
using nlohmann::json;
using OIIO::Strutil::fmt::format;

namespace {

// ---------------------------------------------------------------------------
// Options
// ---------------------------------------------------------------------------

struct FarmOption {
    const char* name;
    const char* args;
    int nargs;
    const char* help;
};

const FarmOption k_farm_options[] = {
    { "farm", "MODE", 1,
        "Run the command as tasks (frames x tiles): slurm = a job array and a dependent merge "
        "job; local = worker processes on this machine" },
    { "j", "N", 1, "local: worker processes (default: cores / --threads)" },
    { "tiles", "N", 1,
        "Split each frame into N bands (--dropletrender:tile=I/N), merged exactly afterwards" },
    { "farmdir", "DIR", 1,
        "The plan, per-task logs, tile parts and status (default: dfx-farm); run the same "
        "command again to resume" },
    { "retries", "N", 1, "Run failed or killed tasks again up to N times (default 2)" },
    { "wait", "", 0, "slurm: wait until the farm is done; exit 1 when it failed" },
    { "farm-cpus", "N", 1, "slurm: CPUs per task (default 1; the task's --threads)" },
    { "farm-sbatch", "'ARGS'", 1, "slurm: extra sbatch options (--partition=..., --time=...)" },
    { "farm-exe", "PATH", 1, "The dfxtool the tasks run (default: this one)" },
};

const FarmOption*
find_farm_option(const std::string& arg)
{
    const ParsedArg parsed = parse_arg(arg);
    if (!parsed.is_option)
        return nullptr;
    for (const FarmOption& o : k_farm_options)
        if (parsed.command == o.name)
            return &o;
    return nullptr;
}

struct FarmOptions {
    std::string mode;
    int jobs = 0;
    int tiles = 1;
    std::string dir = "dfx-farm";
    int retries = 2;
    bool wait = false;
    int cpus = 1;
    std::string sbatch;
    std::string exe;
};

int
farm_error(const std::string& what, const std::string& why)
{
    std::fprintf(stderr, "dfxtool ERROR: %s : %s\n", what.c_str(), why.c_str());
    return EXIT_FAILURE;
}

bool
parse_count(const std::string& option, const std::string& text, long long lo, long long hi,
    int& value, std::string* why)
{
    long long v = 0;
    if (!param_text::parse_integer(text, v) || v < lo || v > hi) {
        *why = format("{} '{}' is not a whole number from {} to {}", option, text, lo, hi);
        return false;
    }
    value = int(v);
    return true;
}

// Split the farm's options from the command the tasks run.
bool
split_farm_options(const std::vector<std::string>& args, FarmOptions& options,
    std::vector<std::string>& command, std::string* why)
{
    for (size_t i = 0; i < args.size(); ++i) {
        const FarmOption* o = find_farm_option(args[i]);
        if (!o) {
            command.push_back(args[i]);
            continue;
        }
        if (o->nargs && i + 1 >= args.size()) {
            *why = format("--{} needs an argument ({})", o->name, o->args);
            return false;
        }
        const std::string name = o->name, value = o->nargs ? args[++i] : "";
        bool ok = true;
        if (name == "farm")
            options.mode = value;
        else if (name == "j")
            ok = parse_count("-j", value, 1, 4096, options.jobs, why);
        else if (name == "tiles")
            ok = parse_count("--tiles", value, 1, 65536, options.tiles, why);
        else if (name == "farmdir")
            options.dir = value;
        else if (name == "retries")
            ok = parse_count("--retries", value, 0, 100, options.retries, why);
        else if (name == "wait")
            options.wait = true;
        else if (name == "farm-cpus")
            ok = parse_count("--farm-cpus", value, 1, 4096, options.cpus, why);
        else if (name == "farm-sbatch")
            options.sbatch = value;
        else if (name == "farm-exe")
            options.exe = value;
        if (!ok)
            return false;
    }
    if (options.mode != "slurm" && options.mode != "local") {
        *why = "--farm '" + options.mode + "': the mode is slurm or local";
        return false;
    }
    if (options.dir.empty()) {
        *why = "--farmdir is empty";
        return false;
    }
    return true;
}

// ---------------------------------------------------------------------------
// Small helpers: files, quoting, processes
// ---------------------------------------------------------------------------

bool
is_file(const std::string& path)
{
    std::error_code ec;
    return fs::is_regular_file(path, ec);
}

bool
write_file_atomic(const std::string& path, const std::string& text, std::string* why)
{
    const std::string tmp = path + ".tmp-" + std::to_string(getpid());
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out << text;
        out.close();
        if (!out) {
            *why = "cannot write '" + tmp + "'";
            return false;
        }
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        *why = "cannot rename '" + tmp + "' to '" + path + "': " + ec.message();
        return false;
    }
    return true;
}

std::string
trimmed(const std::string& s)
{
    return std::string(OIIO::Strutil::strip(s));
}

std::string
read_text(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

std::string
shell_quote(const std::string& s)
{
    if (!s.empty()
        && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                               "0123456789@%+=:,./-_")
            == std::string::npos)
        return s;
    std::string out = "'";
    for (char c : s)
        out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

// A modifier value as parse_arg() reads it back.
std::string
modifier_text(
    const std::string& command, const std::vector<std::pair<std::string, std::string>>& mods)
{
    std::string out = "--" + command;
    for (const auto& [key, value] : mods) {
        const bool plain = value.find_first_of(":'\"") == std::string::npos;
        const char quote = value.find('\'') == std::string::npos ? '\'' : '"';
        out += ":" + key + "=" + (plain ? value : quote + value + quote);
    }
    return out;
}

// Run a shell command and return its standard output; rc in `status`.
std::string
capture(const std::string& command, int& status)
{
    std::string out;
    FILE* p = popen(command.c_str(), "r");
    if (!p) {
        status = -1;
        return out;
    }
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0)
        out.append(buf, n);
    const int rc = pclose(p);
    status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    return out;
}

std::string
this_executable()
{
    std::error_code ec;
    const fs::path p = fs::read_symlink("/proc/self/exe", ec);
    return ec ? std::string("dfxtool") : p.string();
}

bool
on_path(const std::string& program)
{
    int status = 0;
    capture("command -v " + program + " >/dev/null 2>&1", status);
    return status == 0;
}

// "0-3,5,7-9" for a sorted list.
std::string
index_ranges(const std::vector<int>& sorted)
{
    std::string out;
    for (size_t i = 0; i < sorted.size();) {
        size_t j = i;
        while (j + 1 < sorted.size() && sorted[j + 1] == sorted[j] + 1)
            ++j;
        out += (out.empty() ? "" : ",") + std::to_string(sorted[i])
            + (j > i ? "-" + std::to_string(sorted[j]) : "");
        i = j + 1;
    }
    return out;
}

// ---------------------------------------------------------------------------
// The plan
// ---------------------------------------------------------------------------

bool
is_mesh_path(const std::string& path)
{
    return OIIO::Strutil::iends_with(path, ".obj") || OIIO::Strutil::iends_with(path, ".ply");
}

// What one command writes, found in its arguments.
struct CommandOutput {
    size_t arg = 0; // the index of the path argument (-o PATH) or of the --dropletrender
    enum Kind { Image, Mesh, Passes } kind = Image;
    std::string path; // as written (with patterns)
    std::string write_token; // "-o:datatype=half" as given (Image)
    std::string datatype, compression; // -d / --compression in force at this -o
};

std::vector<CommandOutput>
find_outputs(const std::vector<std::string>& command)
{
    std::vector<CommandOutput> outputs;
    std::string datatype, compression;
    for (size_t i = 0; i < command.size(); ++i) {
        const ParsedArg parsed = parse_arg(command[i]);
        if (!parsed.is_option)
            continue;
        const bool has_value = i + 1 < command.size();
        if (parsed.command == "d" && has_value)
            datatype = command[i + 1];
        else if (parsed.command == "compression" && has_value)
            compression = command[i + 1];
        else if (parsed.command == "o" && has_value) {
            CommandOutput out;
            out.arg = i + 1;
            out.path = command[i + 1];
            out.kind = is_mesh_path(out.path) ? CommandOutput::Mesh : CommandOutput::Image;
            out.write_token = command[i];
            out.datatype = datatype, out.compression = compression;
            outputs.push_back(out);
        } else if (parsed.command == "dropletrender") {
            for (const auto& [key, value] : parsed.modifiers)
                if (key == "passes" && !value.empty()) {
                    CommandOutput out;
                    out.arg = i;
                    out.kind = CommandOutput::Passes;
                    out.path = value;
                    // Written as -o writes, with the defaults in force here.
                    out.write_token = "-o";
                    out.datatype = datatype, out.compression = compression;
                    outputs.push_back(out);
                }
        }
    }
    return outputs;
}

// Global options a merge run takes over from the command (colour config,
// memory budget, messages, no-clobber).
std::vector<std::string>
merge_globals(const std::vector<std::string>& command)
{
    std::vector<std::string> out;
    for (size_t i = 0; i < command.size(); ++i) {
        const ParsedArg parsed = parse_arg(command[i]);
        if (!parsed.is_option)
            continue;
        const std::string& c = parsed.command;
        if ((c == "colorconfig" || c == "maxmem" || c == "threads") && i + 1 < command.size()) {
            out.push_back(command[i]);
            out.push_back(command[i + 1]);
        } else if (c == "q" || c == "v" || c == "no-clobber" || c == "noclobber") {
            out.push_back(command[i]);
        }
    }
    return out;
}

struct Sequence {
    std::vector<std::optional<int>> frames; // one {} when the command is not a sequence
    Manifest manifest;
    bool has_manifest = false;
    std::vector<std::string> command; // without --frames RANGE
};

bool
find_sequence(const std::vector<std::string>& command, Sequence& seq, std::string* why)
{
    std::string range, manifest_path;
    bool range_given = false;
    for (size_t i = 0; i < command.size(); ++i) {
        const ParsedArg parsed = parse_arg(command[i]);
        if (parsed.is_option && parsed.command == "frames" && i + 1 < command.size()) {
            range = command[++i];
            range_given = true;
            continue; // each task gets its own --frames
        }
        if (parsed.is_option && parsed.command == "manifest" && i + 1 < command.size())
            manifest_path = command[i + 1];
        seq.command.push_back(command[i]);
    }
    std::vector<int> frames;
    if (range_given && !parse_frame_range(range, frames, why))
        return false;
    if (!manifest_path.empty()) {
        seq.has_manifest = true;
        if (!read_manifest(manifest_path, seq.manifest, why)
            || !select_manifest_rows(seq.manifest, range_given, frames, why))
            return false;
    }
    std::set<int> seen;
    for (int f : frames) {
        if (!seen.insert(f).second) {
            *why = format("frame {} appears twice in the frame range: each frame is one task", f);
            return false;
        }
        seq.frames.push_back(f);
    }
    if (seq.frames.empty())
        seq.frames.push_back(std::nullopt);
    return true;
}

struct PlanBuild {
    json plan;
    std::string error;
};

// The concrete path of `path` in `frame` (patterns and manifest fields filled in).
bool
frame_path(const std::string& path, const std::optional<int>& frame, const Sequence& seq,
    std::string& out, std::string* why)
{
    if (!frame) {
        out = path;
        return true;
    }
    std::vector<std::string> expanded;
    if (!expand_arguments(
            { path }, *frame, seq.has_manifest ? &seq.manifest : nullptr, expanded, why))
        return false;
    out = expanded[0];
    return true;
}

bool
build_plan(const FarmOptions& options, const std::vector<std::string>& user_command, json& plan,
    std::string* why)
{
    Sequence seq;
    if (!find_sequence(user_command, seq, why))
        return false;
    const std::vector<CommandOutput> outputs = find_outputs(seq.command);
    if (outputs.empty()) {
        *why = "the command writes no file (-o): the farm knows a task is done by its outputs";
        return false;
    }
    const int tiles = options.tiles;
    bool renders = false;
    for (const std::string& a : seq.command) {
        const ParsedArg parsed = parse_arg(a);
        if (parsed.is_option && parsed.command == "dropletrender") {
            renders = true;
            for (const auto& kv : parsed.modifiers)
                if (kv.first == "tile" && tiles > 1) {
                    *why = "--tiles " + std::to_string(tiles) + " sets each task's tile=: remove "
                        + "tile= from '" + a + "'";
                    return false;
                }
        }
    }
    if (tiles > 1 && !renders) {
        *why = "--tiles splits --dropletrender, and the command has none";
        return false;
    }
    bool has_threads = false;
    for (const std::string& a : seq.command) {
        const ParsedArg parsed = parse_arg(a);
        has_threads |= parsed.is_option && parsed.command == "threads";
    }
    std::vector<std::string> base = seq.command;
    if (!has_threads) {
        const int hw = std::max(1, int(std::thread::hardware_concurrency()));
        const int threads = options.mode == "slurm"
            ? options.cpus
            : std::max(1, hw / std::max(1, options.jobs ? options.jobs : hw));
        base.insert(base.begin(), { "--threads", std::to_string(threads) });
    }
    const std::vector<CommandOutput> base_outputs = find_outputs(base);
    const std::string dir = fs::absolute(options.dir).lexically_normal().string();

    plan = json::object();
    plan["version"] = 1;
    plan["cwd"] = fs::current_path().string();
    plan["exe"] = options.exe.empty() ? this_executable() : options.exe;
    plan["tiles"] = tiles;
    plan["retries"] = options.retries;
    plan["cpus"] = options.cpus;
    plan["sbatch"] = options.sbatch;
    plan["command"] = user_command;
    json tasks = json::array(), frames = json::array();
    for (const std::optional<int>& frame : seq.frames) {
        const std::string tag = frame ? format("f{}", *frame) : std::string("all");
        const std::string parts = dir + "/parts/" + tag;
        json fr = { { "tag", tag }, { "frame", frame ? json(*frame) : json() },
            { "tasks", json::array() }, { "merges", json::array() }, { "targets", json::array() },
            { "parts", parts } };
        std::vector<std::string> targets(base_outputs.size());
        for (size_t k = 0; k < base_outputs.size(); ++k) {
            if (!frame_path(base_outputs[k].path, frame, seq, targets[k], why))
                return false;
            fr["targets"].push_back(targets[k]);
        }
        for (int t = 1; t <= tiles; ++t) {
            std::vector<std::string> args = base;
            json files = json::array();
            std::vector<bool> drop(args.size(), false);
            for (size_t k = 0; k < base_outputs.size(); ++k) {
                const CommandOutput& out = base_outputs[k];
                const std::string part = format("{}/o{}.t{}.exr", parts, k + 1, t);
                if (tiles == 1) {
                    files.push_back(targets[k]);
                } else if (out.kind == CommandOutput::Image) {
                    // Parts keep the stack's float values exactly; the merge
                    // writes the target the way the command asked.
                    args[out.arg - 1] = "-o:datatype=float:compression=zip";
                    args[out.arg] = part;
                    files.push_back(part);
                } else if (out.kind == CommandOutput::Mesh) {
                    if (t == 1)
                        files.push_back(targets[k]);
                    else
                        drop[out.arg - 1] = drop[out.arg] = true; // written once, by tile 1
                } else {
                    files.push_back(part);
                }
            }
            if (tiles > 1)
                for (size_t i = 0; i < args.size(); ++i) {
                    ParsedArg parsed = parse_arg(args[i]);
                    if (!parsed.is_option || parsed.command != "dropletrender")
                        continue;
                    for (auto& [key, value] : parsed.modifiers)
                        if (key == "passes")
                            for (size_t k = 0; k < base_outputs.size(); ++k)
                                if (base_outputs[k].arg == i && base_outputs[k].path == value)
                                    value = format("{}/o{}.t{}.exr", parts, k + 1, t);
                    parsed.modifiers.emplace_back("tile", format("{}/{}", t, tiles));
                    args[i] = modifier_text(parsed.command, parsed.modifiers);
                }
            std::vector<std::string> kept;
            for (size_t i = 0; i < args.size(); ++i)
                if (!drop[i])
                    kept.push_back(args[i]);
            if (frame) {
                kept.insert(kept.begin(), { "--frames", std::to_string(*frame) });
            }
            fr["tasks"].push_back(tasks.size());
            tasks.push_back({ { "frame", frame ? json(*frame) : json() }, { "tile", t },
                { "tag", tag }, { "args", kept }, { "outputs", files } });
        }
        if (tiles > 1)
            for (size_t k = 0; k < base_outputs.size(); ++k) {
                const CommandOutput& out = base_outputs[k];
                if (out.kind == CommandOutput::Mesh)
                    continue;
                std::vector<std::string> args = merge_globals(base);
                for (int t = 1; t <= tiles; ++t)
                    args.push_back(format("{}/o{}.t{}.exr", parts, k + 1, t));
                args.insert(args.end(), { "--mergetiles", std::to_string(tiles) });
                // The passes, too, are written as the single run's -o would.
                if (!out.datatype.empty())
                    args.insert(args.end(), { "-d", out.datatype });
                if (!out.compression.empty())
                    args.insert(args.end(), { "--compression", out.compression });
                args.insert(args.end(), { out.write_token, targets[k] });
                fr["merges"].push_back({ { "target", targets[k] }, { "args", args } });
            }
        frames.push_back(fr);
    }
    plan["tasks"] = tasks;
    plan["frames"] = frames;
    return true;
}

std::string
plan_path(const std::string& dir)
{
    return dir + "/plan.json";
}

bool
load_plan(const std::string& dir, json& plan, std::string* why)
{
    if (!is_file(plan_path(dir))) {
        *why = "no farm plan in '" + dir + "' (plan.json is missing)";
        return false;
    }
    try {
        plan = json::parse(read_text(plan_path(dir)));
    } catch (const std::exception& e) {
        *why = "'" + plan_path(dir) + "' is not a valid plan: " + e.what();
        return false;
    }
    return true;
}

// ---------------------------------------------------------------------------
// State: what is complete
// ---------------------------------------------------------------------------

std::string
done_marker(const std::string& dir, const json& frame)
{
    return dir + "/done/" + frame["tag"].get<std::string>();
}

bool
frame_merged(const std::string& dir, const json& plan, const json& frame)
{
    if (plan["tiles"].get<int>() == 1)
        return false; // nothing to merge: the tasks' outputs are the targets
    if (!is_file(done_marker(dir, frame)))
        return false;
    for (const json& t : frame["targets"])
        if (!is_file(t.get<std::string>()))
            return false; // a target removed since: render the frame again
    return true;
}

bool
task_complete(const std::string& dir, const json& plan, size_t index)
{
    const json& task = plan["tasks"][index];
    for (const json& fr : plan["frames"])
        if (fr["tag"] == task["tag"] && frame_merged(dir, plan, fr))
            return true;
    for (const json& f : task["outputs"])
        if (!is_file(f.get<std::string>()))
            return false;
    return true;
}

std::vector<int>
incomplete_tasks(const std::string& dir, const json& plan)
{
    std::vector<int> out;
    for (size_t i = 0; i < plan["tasks"].size(); ++i)
        if (!task_complete(dir, plan, i))
            out.push_back(int(i));
    return out;
}

std::string
task_name(const json& plan, int index)
{
    const json& t = plan["tasks"][size_t(index)];
    std::string name = format("task {}", index);
    if (!t["frame"].is_null())
        name += format(" (frame {}", t["frame"].get<int>());
    else
        name += " (";
    if (plan["tiles"].get<int>() > 1)
        name += format("{}tile {}/{}", t["frame"].is_null() ? "" : ", ", t["tile"].get<int>(),
            plan["tiles"].get<int>());
    return name + ")";
}

std::string
task_log(const std::string& dir, int index, int attempt)
{
    return format("{}/logs/task-{}.try{}.log", dir, index, attempt);
}

// Merge every frame whose tasks are complete and that is not merged yet.
bool
merge_frames(const std::string& dir, const json& plan, std::string* why)
{
    if (plan["tiles"].get<int>() == 1)
        return true;
    std::error_code ec;
    fs::create_directories(dir + "/done", ec);
    for (const json& fr : plan["frames"]) {
        if (frame_merged(dir, plan, fr))
            continue;
        for (const json& m : fr["merges"]) {
            const std::vector<std::string> args = m["args"].get<std::vector<std::string>>();
            if (run(args) != EXIT_SUCCESS) {
                *why = "merging " + m["target"].get<std::string>() + " failed (above)";
                return false;
            }
        }
        if (!write_file_atomic(done_marker(dir, fr), "merged\n", why))
            return false;
        fs::remove_all(fr["parts"].get<std::string>(), ec); // the targets hold it all now
    }
    return true;
}

bool
write_status(const std::string& dir, const std::string& text)
{
    std::string why;
    return write_file_atomic(dir + "/status", text + "\n", &why);
}

std::string
failure_report(
    const std::string& dir, const json& plan, const std::vector<int>& failed, int attempts)
{
    std::string text
        = format("failed: {} task(s) incomplete after {} attempt(s):", failed.size(), attempts);
    for (int i : failed)
        text += "\n  " + task_name(plan, i) + ", log " + task_log(dir, i, attempts);
    return text;
}

// ---------------------------------------------------------------------------
// Running: one task, the local pool, Slurm
// ---------------------------------------------------------------------------

int
run_task(const std::string& dir, const std::string& index_text, const std::string& attempt_text)
{
    json plan;
    std::string why;
    int index = 0, attempt = 0;
    if (!load_plan(dir, plan, &why))
        return farm_error("--farm-task", why);
    if (!parse_count(
            "task index", index_text, 0, (long long)(plan["tasks"].size()) - 1, index, &why)
        || !parse_count("attempt", attempt_text, 1, 1000, attempt, &why))
        return farm_error("--farm-task", why);
    std::error_code ec;
    fs::create_directories(dir + "/logs", ec);
    const std::string log = task_log(dir, index, attempt);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd < 0)
        return farm_error("--farm-task", "cannot open the log '" + log + "'");
    std::fflush(stdout), std::fflush(stderr);
    dup2(fd, STDOUT_FILENO), dup2(fd, STDERR_FILENO), close(fd);
    fs::current_path(plan["cwd"].get<std::string>(), ec);
    if (ec)
        return farm_error("--farm-task", "cannot enter '" + plan["cwd"].get<std::string>() + "'");
    if (task_complete(dir, plan, size_t(index))) {
        std::printf("%s: already complete\n", task_name(plan, index).c_str());
        return EXIT_SUCCESS;
    }
    // The tile parts' folder is the farm's; the command's own folders are the user's.
    fs::create_directories(
        dir + "/parts/" + plan["tasks"][size_t(index)]["tag"].get<std::string>(), ec);
    const std::vector<std::string> args
        = plan["tasks"][size_t(index)]["args"].get<std::vector<std::string>>();
    std::string line;
    for (const std::string& a : args)
        line += " " + shell_quote(a);
    std::printf("%s, attempt %d, on %s:\n> dfxtool%s\n", task_name(plan, index).c_str(), attempt,
        std::getenv("SLURMD_NODENAME") ? std::getenv("SLURMD_NODENAME") : "this machine",
        line.c_str());
    std::fflush(stdout);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = run(args);
    std::printf("%s: exit %d after %.2f s\n", task_name(plan, index).c_str(), rc,
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return rc;
}

pid_t
spawn_task(const std::string& exe, const std::string& dir, int index, int attempt)
{
    std::vector<std::string> argv_s
        = { exe, "--farm-task", dir, std::to_string(index), std::to_string(attempt) };
    std::vector<char*> argv;
    for (std::string& a : argv_s)
        argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    if (posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv.data(), environ) != 0)
        return -1;
    return pid;
}

int
run_local(const std::string& dir, const json& plan, int jobs)
{
    const std::string exe = plan["exe"].get<std::string>();
    const int retries = plan["retries"].get<int>();
    const size_t total = plan["tasks"].size();
    std::vector<int> todo = incomplete_tasks(dir, plan);
    std::printf(
        "farm local: %zu task(s), %zu already complete, %d worker(s); plan and logs in %s\n", total,
        total - todo.size(), jobs, dir.c_str());
    std::fflush(stdout);
    int attempt = 0;
    for (attempt = 1; !todo.empty() && attempt <= retries + 1; ++attempt) {
        if (attempt > 1)
            std::printf("farm local: attempt %d for %zu task(s)\n", attempt, todo.size());
        std::map<pid_t, int> running;
        size_t next = 0;
        while (next < todo.size() || !running.empty()) {
            while (next < todo.size() && int(running.size()) < jobs) {
                const pid_t pid = spawn_task(exe, dir, todo[next], attempt);
                if (pid < 0)
                    return farm_error("--farm local", "cannot start '" + exe + "'");
                running[pid] = todo[next++];
            }
            int status = 0;
            const pid_t done = waitpid(-1, &status, 0);
            if (done < 0)
                break;
            const auto it = running.find(done);
            if (it == running.end())
                continue;
            if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
                std::printf("farm local: %s failed (%s); log %s\n",
                    task_name(plan, it->second).c_str(),
                    WIFSIGNALED(status) ? format("signal {}", WTERMSIG(status)).c_str()
                                        : format("exit {}", WEXITSTATUS(status)).c_str(),
                    task_log(dir, it->second, attempt).c_str());
            running.erase(it);
        }
        std::fflush(stdout);
        todo = incomplete_tasks(dir, plan);
    }
    if (!todo.empty()) {
        const std::string report = failure_report(dir, plan, todo, attempt - 1);
        write_status(dir, report);
        return farm_error("--farm local", report);
    }
    std::string why;
    if (!merge_frames(dir, plan, &why)) {
        write_status(dir, "failed: " + why);
        return farm_error("--farm local", why);
    }
    write_status(dir, "done");
    std::printf("farm local: done, %zu frame(s)\n", plan["frames"].size());
    return EXIT_SUCCESS;
}

std::string
sbatch_id(const std::string& out)
{
    std::string id = trimmed(out);
    const size_t semi = id.find(';'); // "id;cluster"
    return semi == std::string::npos ? id : id.substr(0, semi);
}

// Submit the incomplete `tasks` as job arrays (attempt `attempt`) and a finish
// job after them; the job ids go to DIR/slurm/jobs for --wait.
bool
submit_slurm(const std::string& dir, const json& plan, const std::vector<int>& tasks, int attempt,
    std::string* why)
{
    std::error_code ec;
    fs::create_directories(dir + "/slurm", ec);
    fs::create_directories(dir + "/logs", ec);
    const std::string exe = plan["exe"].get<std::string>(), cwd = plan["cwd"].get<std::string>();
    const std::string common = format(
        "sbatch --parsable --chdir={} {}", shell_quote(cwd), plan["sbatch"].get<std::string>());
    // Slurm's default MaxArraySize is 1001: arrays of at most 1000 indices,
    // each script adding its chunk's offset.
    constexpr int chunk = 1000;
    std::map<int, std::vector<int>> by_chunk;
    for (int t : tasks)
        by_chunk[t / chunk].push_back(t % chunk);
    std::vector<std::string> ids;
    for (const auto& [c, indices] : by_chunk) {
        const std::string script = format("{}/slurm/tasks.try{}.chunk{}.sh", dir, attempt, c);
        const std::string text = format("#!/bin/sh\n# DropletFX farm tasks, attempt {}\nexec {} "
                                        "--farm-task {} $(({} + SLURM_ARRAY_TASK_ID)) {}\n",
            attempt, shell_quote(exe), shell_quote(dir), c * chunk, attempt);
        if (!write_file_atomic(script, text, why))
            return false;
        int status = 0;
        const std::string cmd = format("{} --job-name=dfx-farm --array={} --cpus-per-task={} "
                                       "--output={}/logs/slurm-%A_%a.out {}",
            common, index_ranges(indices), plan["cpus"].get<int>(), shell_quote(dir),
            shell_quote(script));
        const std::string out = capture(cmd + " 2>&1", status);
        if (status != 0) {
            *why = "sbatch failed: " + trimmed(out) + "\n> " + cmd;
            return false;
        }
        ids.push_back(sbatch_id(out));
    }
    const std::string finish = format("{}/slurm/finish.try{}.sh", dir, attempt);
    if (!write_file_atomic(finish,
            format("#!/bin/sh\n# DropletFX farm: retry what failed, else merge\nexec {} "
                   "--farm-finish {} {}\n",
                shell_quote(exe), shell_quote(dir), attempt),
            why))
        return false;
    int status = 0;
    const std::string cmd
        = format("{} --job-name=dfx-farm-merge --dependency=afterany:{} --output={} {}", common,
            OIIO::Strutil::join(ids, ":"),
            shell_quote(format("{}/logs/finish.try{}.log", dir, attempt)), shell_quote(finish));
    const std::string out = capture(cmd + " 2>&1", status);
    if (status != 0) {
        *why = "sbatch failed: " + trimmed(out) + "\n> " + cmd;
        return false;
    }
    ids.push_back(sbatch_id(out));
    std::printf("farm slurm: attempt %d: %zu task(s) in job(s) %s, merge job %s\n", attempt,
        tasks.size(),
        OIIO::Strutil::join(std::vector<std::string>(ids.begin(), ids.end() - 1), ",").c_str(),
        ids.back().c_str());
    std::fflush(stdout);
    return write_file_atomic(dir + "/slurm/jobs", OIIO::Strutil::join(ids, ",") + "\n", why);
}

int
run_finish(const std::string& dir, const std::string& attempt_text)
{
    json plan;
    std::string why;
    int attempt = 0;
    if (!load_plan(dir, plan, &why)
        || !parse_count("attempt", attempt_text, 1, 1000, attempt, &why))
        return farm_error("--farm-finish", why);
    std::error_code ec;
    fs::current_path(plan["cwd"].get<std::string>(), ec);
    const std::vector<int> todo = incomplete_tasks(dir, plan);
    if (!todo.empty()) {
        std::printf("farm: after attempt %d, %zu task(s) incomplete:", attempt, todo.size());
        for (int t : todo)
            std::printf(" %d", t);
        std::printf("\n");
        if (attempt <= plan["retries"].get<int>()) {
            if (!submit_slurm(dir, plan, todo, attempt + 1, &why)) {
                write_status(dir, "failed: " + why);
                return farm_error("--farm-finish", why);
            }
            return EXIT_SUCCESS;
        }
        const std::string report = failure_report(dir, plan, todo, attempt);
        write_status(dir, report);
        return farm_error("--farm-finish", report);
    }
    if (!merge_frames(dir, plan, &why)) {
        write_status(dir, "failed: " + why);
        return farm_error("--farm-finish", why);
    }
    write_status(dir, "done");
    std::printf("farm: done, %zu frame(s)\n", plan["frames"].size());
    return EXIT_SUCCESS;
}

// Wait for DIR/status; give up when none of the farm's jobs is known to Slurm
// any more and still no status was written (a job that died before writing).
int
wait_slurm(const std::string& dir)
{
    int gone = 0;
    for (;;) {
        if (is_file(dir + "/status")) {
            const std::string status = trimmed(read_text(dir + "/status"));
            if (status == "done") {
                std::printf("farm slurm: done\n");
                return EXIT_SUCCESS;
            }
            return farm_error("--farm slurm", status);
        }
        int rc = 0;
        const std::string jobs = trimmed(read_text(dir + "/slurm/jobs"));
        const std::string queued
            = trimmed(capture("squeue -h -o %i -j " + shell_quote(jobs) + " 2>/dev/null", rc));
        gone = (rc == 0 && queued.empty()) ? gone + 1 : 0;
        if (gone >= 10)
            return farm_error("--farm slurm",
                "the farm's jobs (" + jobs + ") left the queue without a result; see " + dir
                    + "/logs");
        std::this_thread::sleep_for(std::chrono::seconds(1));
    }
}

int
run_farm(const std::vector<std::string>& args)
{
    FarmOptions options;
    std::vector<std::string> command;
    std::string why;
    if (!split_farm_options(args, options, command, &why))
        return farm_error("--farm", why);
    json plan;
    if (!build_plan(options, command, plan, &why))
        return farm_error("--farm", why);
    const std::string dir = fs::absolute(options.dir).lexically_normal().string();
    std::error_code ec;
    fs::create_directories(dir + "/logs", ec);
    if (ec)
        return farm_error("--farm", "cannot create '" + dir + "': " + ec.message());
    // Resume: the same command in the same folder goes on where it stopped;
    // another command there is refused, never mixed in.
    if (is_file(plan_path(dir))) {
        json old;
        if (!load_plan(dir, old, &why))
            return farm_error("--farm", why);
        if (old["command"] != plan["command"] || old["tiles"] != plan["tiles"])
            return farm_error("--farm",
                "'" + dir + "' holds the plan of another command (or tile count); use another "
                    + "--farmdir or remove it");
    }
    if (!write_file_atomic(plan_path(dir), plan.dump(1) + "\n", &why))
        return farm_error("--farm", why);
    fs::remove(dir + "/status", ec);

    if (options.mode == "local") {
        const int hw = std::max(1, int(std::thread::hardware_concurrency()));
        return run_local(dir, plan, options.jobs ? options.jobs : hw);
    }
    for (const char* program : { "sbatch", "squeue" })
        if (!on_path(program))
            return farm_error("--farm slurm",
                std::string(program) + " is not on PATH (Debian: apt-get install slurm-client)");
    const std::vector<int> todo = incomplete_tasks(dir, plan);
    std::printf("farm slurm: %zu task(s), %zu already complete; plan and logs in %s\n",
        plan["tasks"].size(), plan["tasks"].size() - todo.size(), dir.c_str());
    if (todo.empty()) {
        // Everything rendered: only the merge may be left; it is quick, do it here.
        if (!merge_frames(dir, plan, &why))
            return farm_error("--farm slurm", why);
        write_status(dir, "done");
        std::printf("farm slurm: done\n");
        return EXIT_SUCCESS;
    }
    if (!submit_slurm(dir, plan, todo, 1, &why))
        return farm_error("--farm slurm", why);
    return options.wait ? wait_slurm(dir) : EXIT_SUCCESS;
}

} // namespace

bool
is_farm_command(const std::vector<std::string>& args)
{
    for (const std::string& a : args) {
        const ParsedArg parsed = parse_arg(a);
        if (parsed.is_option
            && (parsed.command == "farm" || parsed.command == "farm-task"
                || parsed.command == "farm-finish"))
            return true;
    }
    return false;
}

int
farm_main(const std::vector<std::string>& args)
{
    const ParsedArg first = args.empty() ? ParsedArg() : parse_arg(args[0]);
    if (first.is_option && first.command == "farm-task") {
        if (args.size() != 4)
            return farm_error("--farm-task", "usage: --farm-task DIR INDEX ATTEMPT");
        return run_task(args[1], args[2], args[3]);
    }
    if (first.is_option && first.command == "farm-finish") {
        if (args.size() != 3)
            return farm_error("--farm-finish", "usage: --farm-finish DIR ATTEMPT");
        return run_finish(args[1], args[2]);
    }
    return run_farm(args);
}

void
print_farm_help()
{
    std::printf("\nFarm (dfxtool --farm MODE [options] <command>; README \"Running on a "
                "cluster\"):\n");
    for (const FarmOption& o : k_farm_options) {
        const std::string head = std::string(std::strlen(o.name) > 1 ? "--" : "-") + o.name
            + (o.nargs ? std::string(" ") + o.args : "");
        std::printf("    %-28s %s\n", head.c_str(), o.help);
    }
}

} // namespace dfx::tool
