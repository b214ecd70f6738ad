// SPDX-License-Identifier: Apache-2.0
#include "dfxtool.h"
#include "farm.h"
#include "frames.h"

#include "commands_io.h"

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <thread>
#include <cstring>
#include <algorithm>
#include <limits>
#include <optional>

#include <OpenImageIO/imageio.h>
#include <OpenImageIO/strutil.h>
#include <OpenColorIO/OpenColorIO.h>
#include <tbb/global_control.h>

#include <dfx/budget.h>
#include <dfx/describe.h>
#include <dfx/finite.h>
#include <dfx/invoke.h>
#include <dfx/mesh.h>
#include <dfx/output_commit.h>
#include <dfx/param_table.h>
#include <dfx/progress.h>
#include <dfx/tiles.h>

namespace fs = std::filesystem;
using OIIO::Strutil::fmt::format;

namespace dfx::tool {

// ---------------------------------------------------------------------------
// Argument grammar
// ---------------------------------------------------------------------------

ParsedArg
parse_arg(const std::string& arg)
{
    ParsedArg parsed;
    // Negative numbers are values, not options.
    const bool numeric = arg.size() > 1 && arg[0] == '-'
        && (std::isdigit(static_cast<unsigned char>(arg[1])) || arg[1] == '.');
    parsed.is_option = arg.size() > 1 && arg[0] == '-' && !numeric;
    if (!parsed.is_option) {
        parsed.command = arg;
        return parsed;
    }
    size_t start = arg[1] == '-' ? 2 : 1; // one or two dashes are equivalent
    // Split on ':' outside quotes.
    std::vector<std::string> pieces(1);
    char quote = 0;
    for (size_t i = start; i < arg.size(); ++i) {
        const char c = arg[i];
        if (quote) {
            if (c == quote)
                quote = 0;
            else
                pieces.back() += c;
        } else if (c == '\'' || c == '"') {
            quote = c;
        } else if (c == ':') {
            pieces.emplace_back();
        } else {
            pieces.back() += c;
        }
    }
    if (quote)
        parsed.error = std::string("unterminated ") + (quote == '\'' ? "'" : "\"") + " quote in '"
            + arg + "'";
    parsed.command = pieces[0];
    for (size_t i = 1; i < pieces.size(); ++i) {
        const size_t eq = pieces[i].find('=');
        // A name cannot start with a digit: ":100" after "compression=dwaa"
        // is the rest of that value (dwaa:100), not a modifier.
        if (eq == std::string::npos && !parsed.modifiers.empty() && !pieces[i].empty()
            && std::isdigit(static_cast<unsigned char>(pieces[i][0]))) {
            parsed.modifiers.back().second += ":" + pieces[i];
            continue;
        }
        if (eq == std::string::npos)
            parsed.modifiers.emplace_back(pieces[i], "1");
        else
            parsed.modifiers.emplace_back(pieces[i].substr(0, eq), pieces[i].substr(eq + 1));
    }
    return parsed;
}

// ---------------------------------------------------------------------------
// Built-in options (the non-operator part of the command line)
// ---------------------------------------------------------------------------

namespace {

class Tool;

/// A modifier of a built-in command (--cmd:name=value). `listed`: named in
/// --help (an alias is accepted but not listed).
struct BuiltinModifier {
    const char* name;
    bool listed;
};

/// One built-in command: its --help entry, the modifiers it accepts and its
/// handler. Global options are applied before execution (handler `set`), the
/// others in order on the stack (handler `run`). The one table below is what
/// parsing, --help, suggestions and the unknown-modifier warning read.
struct Builtin {
    const char* name; // without dashes
    const char* args; // placeholder text
    int nargs; // positional arguments consumed
    const char* section;
    const char* help;
    std::vector<BuiltinModifier> modifiers;
    bool (Tool::*set)(const Builtin& b, const std::string& value); // global, before execution
    bool (Tool::*run)(
        const Builtin& b, const ParsedArg& parsed, const std::vector<std::string>& values);
    bool global() const { return set != nullptr; }
};

/// What each -o modifier sets, defined once: -o's table entry, its help and
/// write_top() read this list.
struct OutputModifier {
    BuiltinModifier modifier;
    std::string WriteOptions::*field;
};
const OutputModifier k_output_modifiers[] = {
    { { "datatype", true }, &WriteOptions::datatype },
    { { "type", false }, &WriteOptions::datatype },
    { { "compression", true }, &WriteOptions::compression },
    { { "display", true }, &WriteOptions::display },
    { { "view", true }, &WriteOptions::view },
    { { "tile", true }, nullptr }, // WxH, parsed in write_top
    { { "scanline", true }, nullptr },
};

std::vector<BuiltinModifier>
output_modifiers()
{
    std::vector<BuiltinModifier> out;
    for (const OutputModifier& m : k_output_modifiers)
        out.push_back(m.modifier);
    return out;
}

/// "help text (options: a=, b=)" for the listed modifiers.
std::string
help_with_modifiers(const Builtin& b)
{
    std::vector<std::string> names;
    for (const BuiltinModifier& m : b.modifiers)
        if (m.listed)
            names.push_back(std::string(m.name) + "=");
    return names.empty()
        ? std::string(b.help)
        : std::string(b.help) + " (options: " + OIIO::Strutil::join(names, ", ") + ")";
}

const std::vector<Builtin>& builtins();

const Builtin*
find_builtin(const std::string& name)
{
    for (const Builtin& b : builtins())
        if (name == b.name)
            return &b;
    return nullptr;
}

/// True when the argument after args[i] is --subimage.
bool
next_is_subimage(const std::vector<std::string>& args, size_t i)
{
    if (i + 1 >= args.size())
        return false;
    const ParsedArg next = parse_arg(args[i + 1]);
    return next.is_option && next.command == "subimage";
}

long
peak_memory_kb()
{
    struct rusage usage { };
    getrusage(RUSAGE_SELF, &usage);
    return usage.ru_maxrss;
}

// ---------------------------------------------------------------------------
// The tool
// ---------------------------------------------------------------------------

struct CommandStat {
    std::string name;
    double seconds = 0;
    long peak_kb = 0;
};

class Tool {
public:
    explicit Tool(std::vector<std::string> args)
        : m_args(std::move(args))
    {
    }
    int main();

    // Global options (Builtin::set), applied before execution.
    bool want_immediate(const Builtin& b, const std::string& value);
    bool set_verbose(const Builtin&, const std::string&) { return m_verbose = true; }
    bool set_quiet(const Builtin&, const std::string&) { return m_quiet = true; }
    bool set_runstats(const Builtin&, const std::string&) { return m_runstats = true; }

    bool set_frames(const Builtin&, const std::string& value);
    bool set_manifest(const Builtin&, const std::string& value)
    {
        m_manifest_path = value;
        return true;
    }
    bool set_colorconfig(const Builtin&, const std::string& value);
    bool set_threads(const Builtin&, const std::string& value);
    bool set_maxmem(const Builtin&, const std::string& value);

    // Commands (Builtin::run), in order on the stack.
    using Values = std::vector<std::string>;
    bool run_read(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_write(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_datatype(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_compression(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_iscolorspace(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_tocolorspace(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_label(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_dup(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_swap(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_pop(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_mergetiles(const Builtin& b, const ParsedArg& parsed, const Values& values);
    // Getting images in and out of a pipeline (commands_io.h).
    bool run_no_clobber(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_tile(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_scanline(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_info(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_subimage(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_ch(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_attrib(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool run_colorconvert(const Builtin& b, const ParsedArg& parsed, const Values& values);

private:
    bool parse_globals(std::vector<std::string>& positional);
    bool load_plugins();
    int run_sequence(const std::vector<std::string>& positional);
    bool execute(const std::vector<std::string>& args);
    bool execute_args(const std::vector<std::string>& args);
    bool execute_builtin(const Builtin& b, const ParsedArg& parsed, const Values& values);
    bool execute_operator(const Operator& op, const ParsedArg& parsed, const Values& values);
    bool need_stack(const Builtin& b, size_t n);
    bool resolve_colorspace(const std::string& cmd, const std::string& name, std::string& resolved);
    bool push_file(const std::string& path, const std::string& colorspace, int subimage = 0,
        const std::string& subimage_name = "", bool warn_subimages = true,
        MeshFrame frame = MeshFrame::YUp);
    /// The top item, its image copied first when another stack entry or
    /// label shares it (metadata edits must not reach those).
    Item& top_for_edit();
    std::string command_line() const;
    bool write_top(const std::string& path, const ParsedArg& parsed);
    bool write_staged(const Item& item, const std::string& path,
        const std::vector<ParamText>& modifiers, const std::string& cmd);

    void print_help() const;
    void print_list_ops() const;
    bool print_help_op(const std::string& name) const;
    void print_runstats() const;

    bool error(const std::string& command, const std::string& why);
    void warning(const std::string& command, const std::string& why) const;
    std::string suggest(const std::string& unknown) const;

    std::vector<std::string> m_args;
    Registry m_registry;
    std::unique_ptr<ColorContext> m_color;
    std::string m_colorconfig;
    bool m_verbose = false, m_quiet = false, m_runstats = false, m_no_clobber = false;
    int m_threads = 0;
    std::string m_frames;
    bool m_frames_given = false; // --frames "" is an error, not "no frames"
    std::string m_manifest_path;
    std::optional<int> m_frame; // the frame (or manifest row) being run
    std::vector<std::string> m_immediate; // --help, --version, ...
    std::string m_help_op;

    // Per-run (per-frame) state.
    std::vector<Item> m_stack;
    std::map<std::string, Item> m_labels;
    std::string m_default_datatype, m_default_compression;
    std::vector<std::pair<std::string, std::string>> m_default_channel_types; // -d CHAN=TYPE
    int m_tile_width = 0, m_tile_height = 0; // --tile
    bool m_scanline = false; // --scanline
    bool m_print_info = false, m_info_verbose = false; // --info, from where it stands
    /// Images as read, by buffer: the file and --iscolorspace, so --subimage
    /// can read another subimage of it.
    struct ReadRecord {
        std::string path, colorspace;
    };
    std::map<const OIIO::ImageBuf*, ReadRecord> m_read_records;
    bool m_next_is_subimage = false; // a read followed by --subimage does not warn
    bool m_wrote_output = false, m_modified_since_write = false;
    std::vector<CommandStat> m_stats;
    bool m_failed = false;
    OutputCommit m_outputs; // this run's outputs, renamed when all of it succeeded
};

const std::vector<Builtin>&
builtins()
{
    using T = Tool;
    static const std::vector<Builtin> table = {
        { "help", "", 0, "General", "Print help and exit", {}, &T::want_immediate, nullptr },
        { "version", "", 0, "General", "Print the version and exit", {}, &T::want_immediate,
            nullptr },
        { "list-ops", "", 0, "General", "List the operators found in plugins, with their origin",
            {}, &T::want_immediate, nullptr },
        { "help-op", "NAME", 1, "General", "Print the declaration of one operator (name or verb)",
            {}, &T::want_immediate, nullptr },
        { "v", "", 0, "General", "Verbose: per-command info, progress as lines when not a terminal",
            {}, &T::set_verbose, nullptr },
        { "q", "", 0, "General", "Quiet: no warnings, no progress", {}, &T::set_quiet, nullptr },
        { "runstats", "", 0, "General", "Print time and peak memory per command", {},
            &T::set_runstats, nullptr },
        { "threads", "N", 1, "General", "Number of threads (0 = all cores)", {}, &T::set_threads,
            nullptr },
        { "no-clobber", "", 0, "Writing",
            "Do not overwrite existing files with the outputs that follow (a warning, not an "
            "error)",
            {}, nullptr, &T::run_no_clobber },
        { "noclobber", "", 0, "Writing", "Same as --no-clobber", {}, nullptr, &T::run_no_clobber },
        { "frames", "RANGE", 1, "General",
            "Run the command once per frame (1-10, 1-10x2, 1,3,5); '#' = 4 digits, '@' = 1 digit, "
            "'%04d' in arguments",
            {}, &T::set_frames, nullptr },
        { "manifest", "FILE", 1, "General",
            "Run the command once per row of a CSV/JSON table: '{column}' is the row's value, the "
            "row number (1-based; --frames selects rows) is the frame number",
            {}, &T::set_manifest, nullptr },
        { "maxmem", "SIZE", 1, "General",
            "Memory budget checked before large allocations (512M, 4G, ...; default half of RAM)",
            {}, &T::set_maxmem, nullptr },
        { "colorconfig", "FILE", 1, "Colour",
            "OCIO config to use (overrides $OCIO and the bundled config)", {}, &T::set_colorconfig,
            nullptr },
        { "i", "FILE", 1, "Reading",
            "Read an image or a mesh file (.obj .ply .gltf .glb), the same as a bare name; "
            "frame=zup turns a Z-up mesh file to DropletFX's +Y up",
            { { "colorspace", true }, { "frame", true } }, nullptr, &T::run_read },
        { "info", "", 0, "Reading",
            "Print resolution and basic info on the inputs read after it; with -v (or "
            ":verbose=1) every attribute",
            { { "verbose", true } }, nullptr, &T::run_info },
        { "subimage", "N", 1, "Reading",
            "Replace the top image (as read) by subimage N of its file, by index or by name", {},
            nullptr, &T::run_subimage },
        { "o", "FILE", 1, "Writing", "Write the top of the stack, without popping",
            output_modifiers(), nullptr, &T::run_write },
        { "d", "TYPE", 1, "Writing",
            "Data type of subsequent outputs ('-d CHAN=TYPE' for one channel): uint8, sint8, "
            "uint10, uint12, uint16, sint16, uint32, sint32, half, float, double",
            {}, nullptr, &T::run_datatype },
        { "tile", "W H", 2, "Writing", "Write subsequent outputs tiled with this tile size", {},
            nullptr, &T::run_tile },
        { "scanline", "", 0, "Writing", "Write subsequent outputs as scanlines (not tiled)", {},
            nullptr, &T::run_scanline },
        { "compression", "NAME", 1, "Writing",
            "Compression of subsequent outputs (EXR: zip, piz, dwaa:45, none, ...)", {}, nullptr,
            &T::run_compression },
        { "iscolorspace", "NAME", 1, "Colour",
            "Set the colour space of the top image (metadata only; pixels are converted when an "
            "operator reads it)",
            {}, nullptr, &T::run_iscolorspace },
        { "tocolorspace", "NAME", 1, "Colour", "Convert the top image to the named colour space",
            {}, nullptr, &T::run_tocolorspace },
        { "colorconvert", "SRC DST", 2, "Colour",
            "Convert the top image's pixels from colour space SRC to DST (and tag it DST)", {},
            nullptr, &T::run_colorconvert },
        { "attrib", "NAME VALUE", 2, "Metadata",
            "Set an attribute of the top image (type inferred: int, float or string; "
            "an empty VALUE erases it); colour tags re-tag the image",
            { { "type", true } }, nullptr, &T::run_attrib },
        { "sattrib", "NAME VALUE", 2, "Metadata", "Set a string attribute of the top image", {},
            nullptr, &T::run_attrib },
        { "ch", "CHANLIST", 1, "Stack",
            "Select or shuffle channels of the top image (R,G,B; B,G,R; 2,1,0; A=1.0; Y=R; =0.5)",
            {}, nullptr, &T::run_ch },
        { "label", "NAME", 1, "Stack", "Name the top item; the bare NAME pushes it again later", {},
            nullptr, &T::run_label },
        { "dup", "", 0, "Stack", "Push a copy of the top item", {}, nullptr, &T::run_dup },
        { "swap", "", 0, "Stack", "Swap the two top items", {}, nullptr, &T::run_swap },
        { "pop", "", 0, "Stack", "Discard the top item", {}, nullptr, &T::run_pop },
        { "mergetiles", "N", 1, "Stack",
            "Pop N tiles (--dropletrender:tile=I/N outputs, read from files) and push the image "
            "they make: each at its data window, equal where they overlap, covering the display "
            "window",
            {}, nullptr, &T::run_mergetiles },
    };
    return table;
}

bool
Tool::error(const std::string& command, const std::string& why)
{
    std::fprintf(stderr, "dfxtool ERROR: %s : %s\n", command.c_str(), why.c_str());
    std::fprintf(stderr, "Full command line was:\n> %s\n", command_line().c_str());
    m_failed = true;
    return false;
}

std::string
Tool::command_line() const
{
    std::string line = "dfxtool";
    for (const auto& a : m_args)
        line += " " + (a.find_first_of(" \t'\"") == std::string::npos ? a : "'" + a + "'");
    return line;
}

void
Tool::warning(const std::string& command, const std::string& why) const
{
    if (!m_quiet)
        std::fprintf(stderr, "dfxtool WARNING: %s : %s\n", command.c_str(), why.c_str());
}

std::string
Tool::suggest(const std::string& unknown) const
{
    std::string best;
    int best_distance = 1 << 30;
    auto consider = [&](const std::string& candidate) {
        const int d = edit_distance(unknown, candidate);
        if (d < best_distance) {
            best_distance = d;
            best = candidate;
        }
    };
    for (const Builtin& b : builtins())
        consider(b.name);
    for (const Operator* op : m_registry.operators())
        consider(op->decl().verb);
    if (best.empty() || best_distance > std::max<int>(3, int(unknown.size()) / 2))
        return "";
    return best;
}

bool
Tool::parse_globals(std::vector<std::string>& positional)
{
    for (size_t i = 0; i < m_args.size(); ++i) {
        const ParsedArg parsed = parse_arg(m_args[i]);
        const Builtin* b = parsed.is_option ? find_builtin(parsed.command) : nullptr;
        if (!b || !b->global()) {
            positional.push_back(m_args[i]);
            continue;
        }
        if (b->nargs > 0 && i + b->nargs >= m_args.size()) {
            return error(m_args[i],
                format("needs {} argument{} ({})", b->nargs, b->nargs > 1 ? "s" : "", b->args));
        }
        const std::string value = b->nargs ? m_args[i + 1] : "";
        i += b->nargs;
        if (!(this->*(b->set))(*b, value))
            return false;
    }
    return true;
}

bool
Tool::want_immediate(const Builtin& b, const std::string& value)
{
    m_immediate.push_back(b.name);
    if (std::string(b.name) == "help-op")
        m_help_op = value;
    return true;
}

bool
Tool::set_frames(const Builtin&, const std::string& value)
{
    m_frames = value;
    m_frames_given = true;
    return true;
}

bool
Tool::set_colorconfig(const Builtin&, const std::string& value)
{
    m_colorconfig = value;
    return true;
}

bool
Tool::set_threads(const Builtin&, const std::string& value)
{
    long long n = 0;
    if (!param_text::parse_integer(value, n) || n < 0 || n > 4096)
        return error("--threads",
            "'" + value + "' is not a thread count (a whole number from 0 to 4096; 0 = all cores)");
    m_threads = int(n);
    return true;
}

bool
Tool::set_maxmem(const Builtin&, const std::string& value)
{
    std::uint64_t bytes = 0;
    if (!parse_memory_size(value, bytes) || bytes == 0)
        return error("--maxmem",
            "'" + value
                + "' is not a memory size (a positive number with an optional K, M, G or T)");
    set_memory_budget(bytes, "--maxmem " + value);
    return true;
}

bool
Tool::load_plugins()
{
    m_registry.load_plugins(Registry::default_search_path());
    for (const std::string& w : m_registry.take_warnings())
        warning("plugins", w);
    return true;
}

int
Tool::main()
{
    std::vector<std::string> positional;
    if (!parse_globals(positional))
        return EXIT_FAILURE;
    load_plugins();

    for (const std::string& what : m_immediate) {
        if (what == "help")
            print_help();
        else if (what == "version")
            std::printf("dfxtool %s (DropletFX), OpenImageIO %s, OpenColorIO %s\n",
                DFX_VERSION_STRING, OIIO_VERSION_STRING, OCIO_VERSION);
        else if (what == "list-ops")
            print_list_ops();
        else if (what == "help-op" && !print_help_op(m_help_op))
            return EXIT_FAILURE;
    }
    if (!m_immediate.empty())
        return EXIT_SUCCESS;
    if (m_args.empty()) {
        std::printf("dfxtool -- DropletFX operators, oiiotool style\n"
                    "Usage: dfxtool [filename|command]...\nFor detailed help: dfxtool --help\n");
        return EXIT_SUCCESS;
    }

    std::string why;
    m_color = ColorContext::create(m_colorconfig, &why);
    if (!m_color) {
        error("--colorconfig", why);
        return EXIT_FAILURE;
    }
    OIIO::attribute("threads", m_threads);
    install_temporary_cleanup();
    std::unique_ptr<tbb::global_control> tbb_threads;
    if (m_threads > 0)
        tbb_threads = std::make_unique<tbb::global_control>(
            tbb::global_control::max_allowed_parallelism, size_t(m_threads));

    return run_sequence(positional);
}

int
Tool::run_sequence(const std::vector<std::string>& positional)
{
    std::vector<int> frames;
    std::string why;
    if (m_frames_given && !parse_frame_range(m_frames, frames, &why)) {
        error("--frames", why);
        return EXIT_FAILURE;
    }
    Manifest manifest;
    if (!m_manifest_path.empty()
        && !(read_manifest(m_manifest_path, manifest, &why)
            && select_manifest_rows(manifest, m_frames_given, frames, &why))) {
        error(m_frames_given ? "--frames" : "--manifest", why);
        return EXIT_FAILURE;
    }
    const auto start = std::chrono::steady_clock::now();
    if (frames.empty()) {
        if (!execute(positional))
            return EXIT_FAILURE;
    } else {
        for (size_t f = 0; f < frames.size(); ++f) {
            std::vector<std::string> args;
            if (!expand_arguments(positional, frames[f],
                    m_manifest_path.empty() ? nullptr : &manifest, args, &why)) {
                error(m_manifest_path.empty() ? "--frames" : "--manifest", why);
                return EXIT_FAILURE;
            }
            m_frame = frames[f];
            const auto t0 = std::chrono::steady_clock::now();
            if (!execute(args))
                return EXIT_FAILURE;
            if (m_runstats)
                std::fprintf(stderr, "End iteration %zu (frame %d): %5.2f s  peak %.1f MB\n", f,
                    frames[f],
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                    peak_memory_kb() / 1024.0);
        }
    }
    if (m_runstats) {
        const double total
            = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::fprintf(stderr, "\nThreads: %d\ndfxtool runtime statistics:\n  Total time: %.2f s\n",
            m_threads ? m_threads : int(std::thread::hardware_concurrency()), total);
        print_runstats();
    }
    return EXIT_SUCCESS;
}

void
Tool::print_runstats() const
{
    std::map<std::string, double> seconds;
    std::vector<std::string> order;
    for (const CommandStat& s : m_stats) {
        if (!seconds.count(s.name))
            order.push_back(s.name);
        seconds[s.name] += s.seconds;
    }
    for (const std::string& name : order)
        std::fprintf(stderr, "      %-12s : %6.2f s\n", name.c_str(), seconds[name]);
    std::fprintf(stderr, "  Per command (in order): time, peak memory of the process so far\n");
    for (const CommandStat& s : m_stats)
        std::fprintf(stderr, "      %-12s : %6.2f s  %8.1f MB\n", s.name.c_str(), s.seconds,
            s.peak_kb / 1024.0);
    std::fprintf(stderr, "  Peak memory:    %.1f MB\n", peak_memory_kb() / 1024.0);
}

bool
Tool::execute(const std::vector<std::string>& args)
{
    // All outputs of the command are committed together, only on success.
    m_outputs.abort();
    if (!execute_args(args)) {
        m_outputs.abort();
        return false;
    }
    std::vector<std::string> warnings;
    std::string why;
    const bool ok = m_outputs.commit(warnings, &why);
    for (const std::string& w : warnings)
        warning("-o", w);
    return ok || error("-o", why);
}

bool
Tool::execute_args(const std::vector<std::string>& args)
{
    m_stack.clear();
    m_labels.clear();
    m_wrote_output = m_modified_since_write = false;
    // Positional settings start afresh on every run (frame).
    m_no_clobber = m_scanline = m_print_info = m_info_verbose = false;
    m_tile_width = m_tile_height = 0;
    m_default_datatype.clear();
    m_default_compression.clear();
    m_default_channel_types.clear();
    m_read_records.clear();
    for (size_t i = 0; i < args.size(); ++i) {
        const ParsedArg parsed = parse_arg(args[i]);
        if (!parsed.error.empty())
            return error(args[i], parsed.error);
        const auto t0 = std::chrono::steady_clock::now();
        std::string stat_name;
        bool ok = true;
        if (!parsed.is_option) {
            // A label pushes its item again; anything else is a file to read.
            auto it = m_labels.find(parsed.command);
            if (it != m_labels.end())
                m_stack.push_back(it->second);
            else
                ok = push_file(parsed.command, "", 0, "", !next_is_subimage(args, i));
            stat_name = "read";
        } else if (const Builtin* b = find_builtin(parsed.command)) {
            if (b->global()) {
                i += b->nargs; // handled before execution
                continue;
            }
            if (b->nargs > 0 && i + b->nargs >= args.size())
                return error(args[i], format("needs an argument ({})", b->args));
            std::vector<std::string> values(args.begin() + i + 1, args.begin() + i + 1 + b->nargs);
            i += b->nargs;
            m_next_is_subimage = next_is_subimage(args, i);
            ok = execute_builtin(*b, parsed, values);
            stat_name = b->name;
        } else if (const Operator* op = m_registry.find_by_verb(parsed.command)) {
            const size_t npos = op->decl().positional.size();
            if (npos > 0 && i + npos >= args.size())
                return error(args[i],
                    format("needs {} argument(s): {}", npos,
                        OIIO::Strutil::join(op->decl().positional, " ")));
            std::vector<std::string> values(args.begin() + i + 1, args.begin() + i + 1 + npos);
            i += npos;
            ok = execute_operator(*op, parsed, values);
            stat_name = op->decl().verb;
        } else {
            const std::string hint = suggest(parsed.command);
            return error(args[i],
                "unknown command"
                    + (hint.empty() ? std::string() : ". Did you mean --" + hint + "?"));
        }
        if (!ok)
            return false;
        m_stats.push_back({ stat_name,
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
            peak_memory_kb() });
    }
    // As oiiotool: printing info is output enough.
    if (!m_wrote_output && !m_stack.empty() && !m_print_info)
        warning("dfxtool", "produced no output. Did you forget -o?");
    else if (m_modified_since_write)
        warning("dfxtool", "modified images without outputting them. Did you forget -o?");
    return true;
}

bool
Tool::push_file(const std::string& path, const std::string& colorspace, int subimage,
    const std::string& subimage_name, bool warn_subimages, MeshFrame frame)
{
    Item item;
    std::string why;
    ReadOptions options;
    options.colorspace = colorspace;
    options.subimage = subimage;
    options.subimage_name = subimage_name;
    options.warn_subimages = warn_subimages;
    options.frame = frame;
    std::vector<std::string> warnings;
    // A file this command wrote earlier is read from its uncommitted temporary.
    const std::string staged = m_outputs.staged_temporary(path);
    if (!read_item(staged.empty() ? path : staged, *m_color, options, item, &why, &warnings))
        return error("read " + path, why);
    for (const std::string& w : warnings)
        warning("read " + path, w);
    item.source = path;
    if (m_print_info)
        std::printf("%s", describe_info(item, path, m_info_verbose || m_verbose).c_str());
    if (item.image)
        m_read_records[item.image.get()] = { path, colorspace };
    m_stack.push_back(std::move(item));
    return true;
}

bool
Tool::need_stack(const Builtin& b, size_t n)
{
    if (m_stack.size() < n)
        return error(std::string("--") + b.name,
            format("needs {} item{} on the stack, found {}", n, n > 1 ? "s" : "", m_stack.size()));
    return true;
}

bool
Tool::execute_builtin(const Builtin& b, const ParsedArg& parsed, const Values& values)
{
    // A modifier the table does not list for this command is a warning.
    std::vector<std::string> known;
    for (const BuiltinModifier& m : b.modifiers)
        known.emplace_back(m.name);
    for (const auto& [key, value] : parsed.modifiers)
        if (std::find(known.begin(), known.end(), key) == known.end())
            warning(std::string("--") + b.name,
                "unknown modifier '" + key + "' ignored (known: "
                    + (known.empty() ? std::string("none") : OIIO::Strutil::join(known, ", "))
                    + ")");
    return (this->*(b.run))(b, parsed, values);
}

bool
Tool::run_read(const Builtin&, const ParsedArg& parsed, const Values& values)
{
    std::string colorspace;
    MeshFrame frame = MeshFrame::YUp;
    for (const auto& [key, value] : parsed.modifiers) {
        if (key == "colorspace")
            colorspace = value;
        if (key == "frame" && !parse_mesh_frame(value, frame))
            return error("-i", "frame=" + value + " is not yup or zup");
        if (key == "frame" && !is_mesh_import_file(values[0]))
            return error("-i",
                "frame= applies to mesh files (.obj .ply .gltf .glb), not '" + values[0] + "'");
    }
    return push_file(values[0], colorspace, 0, "", !m_next_is_subimage, frame);
}

bool
Tool::run_write(const Builtin& b, const ParsedArg& parsed, const Values& values)
{
    return need_stack(b, 1) && write_top(values[0], parsed);
}

bool
Tool::run_datatype(const Builtin& b, const ParsedArg&, const Values& values)
{
    // '-d TYPE' for every channel, '-d CHAN=TYPE' for one (oiiotool).
    const size_t eq = values[0].find('=');
    const std::string type = eq == std::string::npos ? values[0] : values[0].substr(eq + 1);
    OIIO::TypeDesc t;
    int bits = 0;
    std::string why;
    if (!parse_datatype(type, t, bits, &why))
        return error(std::string("-") + b.name, why);
    if (eq == std::string::npos)
        m_default_datatype = type;
    else if (eq == 0)
        return error(std::string("-") + b.name,
            "'" + values[0] + "' names no channel (use -d TYPE or -d CHAN=TYPE)");
    else
        m_default_channel_types.emplace_back(values[0].substr(0, eq), type);
    return true;
}

bool
Tool::run_compression(const Builtin&, const ParsedArg&, const Values& values)
{
    m_default_compression = values[0];
    return true;
}

bool
Tool::resolve_colorspace(const std::string& cmd, const std::string& name, std::string& resolved)
{
    resolved = m_color->resolve(name);
    if (resolved.empty())
        return error(cmd,
            "unknown colour space '" + name
                + "' (known: " + OIIO::Strutil::join(m_color->colorspace_names(), ", ") + ")");
    return true;
}

bool
Tool::run_iscolorspace(const Builtin& b, const ParsedArg&, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    std::string resolved;
    if (!need_stack(b, 1) || !resolve_colorspace(cmd, values[0], resolved))
        return false;
    Item& top = m_stack.back();
    if (top.is_mesh())
        return error(cmd, "the top of the stack is a mesh list");
    top.colorspace = resolved;
    top.is_data = m_color->is_data(resolved);
    return true;
}

bool
Tool::run_tocolorspace(const Builtin& b, const ParsedArg&, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    std::string resolved;
    if (!need_stack(b, 1) || !resolve_colorspace(cmd, values[0], resolved))
        return false;
    Item& top = m_stack.back();
    if (top.is_mesh() || top.is_data)
        return error(cmd, "the top of the stack is not a colour image");
    auto converted = std::make_shared<OIIO::ImageBuf>();
    std::string why;
    if (!m_color->convert(*converted, *top.image, top.colorspace, resolved, &why, m_threads))
        return error(cmd, why);
    top.image = converted;
    top.colorspace = resolved;
    m_modified_since_write = true;
    return true;
}

bool
Tool::run_label(const Builtin& b, const ParsedArg&, const Values& values)
{
    if (!need_stack(b, 1))
        return false;
    m_labels[values[0]] = m_stack.back();
    return true;
}

bool
Tool::run_dup(const Builtin& b, const ParsedArg&, const Values&)
{
    if (!need_stack(b, 1))
        return false;
    m_stack.push_back(m_stack.back());
    return true;
}

bool
Tool::run_swap(const Builtin& b, const ParsedArg&, const Values&)
{
    if (!need_stack(b, 2))
        return false;
    std::swap(m_stack[m_stack.size() - 1], m_stack[m_stack.size() - 2]);
    return true;
}

bool
Tool::run_pop(const Builtin& b, const ParsedArg&, const Values&)
{
    if (!need_stack(b, 1))
        return false;
    m_stack.pop_back();
    return true;
}

bool
Tool::run_mergetiles(const Builtin& b, const ParsedArg&, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    long long n = 0;
    if (!param_text::parse_integer(values[0], n) || n < 1 || n > 65536)
        return error(cmd, "'" + values[0] + "' is not a tile count (1 to 65536)");
    if (!need_stack(b, size_t(n)))
        return false;
    std::vector<const OIIO::ImageBuf*> tiles;
    std::vector<std::string> names;
    const size_t first = m_stack.size() - size_t(n);
    for (size_t k = first; k < m_stack.size(); ++k) {
        if (!m_stack[k].image)
            return error(cmd, "'" + m_stack[k].source + "' is a mesh list, not a tile");
        tiles.push_back(m_stack[k].image.get());
        names.push_back(m_stack[k].source);
    }
    auto merged = std::make_shared<OIIO::ImageBuf>();
    std::string why;
    if (!paste_tiles(*merged, tiles, names, &why))
        return error(cmd, why);
    Item item = m_stack[first];
    item.image = merged;
    item.source = "mergetiles";
    m_stack.resize(first);
    m_stack.push_back(std::move(item));
    m_modified_since_write = true;
    return true;
}

bool
Tool::run_no_clobber(const Builtin&, const ParsedArg&, const Values&)
{
    // Positional, as oiiotool: outputs before it are written as usual.
    m_no_clobber = true;
    return true;
}

bool
Tool::run_tile(const Builtin& b, const ParsedArg&, const Values& values)
{
    long long w = 0, h = 0;
    if (!param_text::parse_integer(values[0], w) || !param_text::parse_integer(values[1], h)
        || w <= 0 || h <= 0 || w > 65536 || h > 65536)
        return error(std::string("--") + b.name,
            "'" + values[0] + " " + values[1]
                + "' is not a tile size (two whole numbers from 1 to 65536)");
    m_tile_width = int(w);
    m_tile_height = int(h);
    m_scanline = false;
    return true;
}

bool
Tool::run_scanline(const Builtin&, const ParsedArg&, const Values&)
{
    m_scanline = true;
    m_tile_width = m_tile_height = 0;
    return true;
}

bool
Tool::run_info(const Builtin&, const ParsedArg& parsed, const Values&)
{
    m_print_info = true;
    for (const auto& [key, value] : parsed.modifiers)
        if (key == "verbose")
            m_info_verbose = value != "0";
    return true;
}

Item&
Tool::top_for_edit()
{
    Item& top = m_stack.back();
    if (top.image && top.image.use_count() > 1) {
        auto copy = std::make_shared<OIIO::ImageBuf>();
        copy->copy(*top.image);
        top.image = copy;
    }
    return top;
}

bool
Tool::run_subimage(const Builtin& b, const ParsedArg&, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    if (!need_stack(b, 1))
        return false;
    const Item& top = m_stack.back();
    const auto record = top.image ? m_read_records.find(top.image.get()) : m_read_records.end();
    if (record == m_read_records.end())
        return error(cmd,
            "the top of the stack ('" + top.source
                + "') is not an image as read from a file; put --subimage right after the file");
    const ReadRecord read = record->second;
    long long index = 0;
    const bool by_index = param_text::parse_integer(values[0], index);
    if (by_index && (index < 0 || index > std::numeric_limits<int>::max()))
        return error(cmd, "'" + values[0] + "' is not a subimage index (0, 1, ...)");
    m_stack.pop_back();
    return push_file(read.path, read.colorspace, by_index ? int(index) : 0,
        by_index ? std::string() : values[0], /*warn_subimages=*/false);
}

bool
Tool::run_ch(const Builtin& b, const ParsedArg&, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    if (!need_stack(b, 1))
        return false;
    Item& top = m_stack.back();
    if (top.is_mesh())
        return error(cmd, "the top of the stack is a mesh list");
    auto shuffled = std::make_shared<OIIO::ImageBuf>();
    std::string why;
    if (!shuffle_channels(*top.image, values[0], *shuffled, &why))
        return error(cmd, "'" + top.source + "': " + why);
    top.image = shuffled;
    m_modified_since_write = true;
    return true;
}

bool
Tool::run_attrib(const Builtin& b, const ParsedArg& parsed, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    if (!need_stack(b, 1))
        return false;
    if (m_stack.back().is_mesh())
        return error(cmd, "the top of the stack is a mesh list");
    std::string type = std::string(b.name) == "sattrib" ? "string" : "";
    for (const auto& [key, value] : parsed.modifiers)
        if (key == "type")
            type = value;
    const std::string& name = values[0];
    const std::string& value = values[1];
    Item& top = top_for_edit();
    OIIO::ImageSpec& spec = top.image->specmod();
    std::string why;
    if (!is_colour_tag(name)) {
        if (!set_attribute(spec, name, value, type, &why))
            return error(cmd, why);
        m_modified_since_write = true;
        return true;
    }
    // A colour tag names the pixels' colour space: the item is re-tagged
    // (as --iscolorspace), since outputs are tagged from it.
    OIIO::ImageSpec probe;
    if (!set_attribute(probe, name, value, type, &why))
        return error(cmd, why);
    std::vector<std::string> notes;
    const std::string found = identify_colorspace(probe,
        OIIO::Strutil::iequals(name, "chromaticities") ? OIIO::TypeFloat : spec.format, "",
        *m_color, &notes, "--attrib " + name);
    if (!notes.empty() || m_color->resolve(found).empty())
        return error(cmd,
            "'" + value + "' names no colour space of the config"
                + (notes.empty() ? std::string() : " (" + notes[0] + ")"));
    set_attribute(spec, name, value, type, &why);
    top.colorspace = m_color->resolve(found);
    top.is_data = m_color->is_data(top.colorspace);
    m_modified_since_write = true;
    return true;
}

bool
Tool::run_colorconvert(const Builtin& b, const ParsedArg&, const Values& values)
{
    const std::string cmd = std::string("--") + b.name;
    std::string from, to;
    if (!need_stack(b, 1) || !resolve_colorspace(cmd, values[0], from)
        || !resolve_colorspace(cmd, values[1], to))
        return false;
    Item& top = m_stack.back();
    if (top.is_mesh())
        return error(cmd, "the top of the stack is a mesh list");
    // oiiotool: the pixels are taken to be in SRC, whatever the tag said.
    auto converted = std::make_shared<OIIO::ImageBuf>();
    std::string why;
    if (!m_color->convert(*converted, *top.image, from, to, &why, m_threads))
        return error(cmd, why);
    top.image = converted;
    top.colorspace = to;
    top.is_data = m_color->is_data(to);
    m_modified_since_write = true;
    return true;
}

bool
Tool::write_top(const std::string& path, const ParsedArg& parsed)
{
    if (!write_staged(m_stack.back(), path, parsed.modifiers, "-o"))
        return false;
    m_wrote_output = true;
    m_modified_since_write = false;
    return true;
}

// `item` to `path` as -o writes it: the -d / --compression defaults, then
// `modifiers` (-o's :datatype= and the like); `cmd` names the command in messages.
bool
Tool::write_staged(const Item& item, const std::string& path,
    const std::vector<ParamText>& modifiers, const std::string& cmd)
{
    WriteOptions options;
    options.datatype = m_default_datatype;
    options.compression = m_default_compression;
    options.no_clobber = m_no_clobber;
    options.channel_types = m_default_channel_types;
    options.tile_width = m_tile_width;
    options.tile_height = m_tile_height;
    options.scanline = m_scanline;
    // Provenance, as oiiotool: "<tool> <version> : <command line>".
    options.history = command_line();
    options.software = std::string("DropletFX ") + DFX_VERSION_STRING + " : " + options.history;
    for (const auto& [key, value] : modifiers) {
        for (const OutputModifier& m : k_output_modifiers)
            if (key == m.modifier.name && m.field)
                options.*(m.field) = value;
        if (key == "scanline")
            options.scanline = value != "0";
        if (key == "tile") {
            // oiiotool spells it -o:tile=WxH
            int w = 0, h = 0;
            char x = 0, rest = 0;
            if (std::sscanf(value.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || x != 'x' || w <= 0
                || h <= 0 || w > 65536 || h > 65536)
                return error(
                    "-o " + path, "tile='" + value + "' is not a tile size WxH (e.g. tile=64x64)");
            options.tile_width = w;
            options.tile_height = h;
            options.scanline = false;
        }
    }
    // Written to a temporary now, renamed when the whole command succeeded
    // (Tool::execute); --no-clobber is checked again, atomically, then.
    std::error_code ec;
    const bool exists = fs::exists(path, ec) && !fs::is_directory(path, ec);
    if (!(m_no_clobber && exists))
        options.write_to = m_outputs.stage(path, m_no_clobber);
    const WriteResult result = write_item(item, path, *m_color, options);
    if (!result.ok)
        return error(cmd == "-o" ? "-o " + path : cmd, result.error);
    if (!result.warning.empty())
        warning(cmd, result.warning);
    if (m_verbose && result.written)
        std::fprintf(stderr, "Wrote %s\n", path.c_str());
    return true;
}

bool
Tool::execute_operator(
    const Operator& op, const ParsedArg& parsed, const std::vector<std::string>& values)
{
    const OpDecl& decl = op.decl();
    const std::string cmd = "--" + decl.verb;

    // 1. Parameters: modifiers and positional arguments, checked against the
    //    declaration; an unknown modifier is a warning (dfx/invoke.h).
    Params params(&decl);
    std::vector<std::string> unknown;
    std::string why;
    const bool params_ok = make_params(decl, parsed.modifiers, values, params, unknown, &why);
    for (const std::string& name : unknown)
        warning(cmd,
            "unknown modifier '" + name + "' ignored (known: " + known_params_text(decl) + ")");
    if (!params_ok)
        return error(cmd, why);

    // 2. Inputs, popped from the top: the last declared input is the top of
    //    the stack; an optional input is taken only when the top item is of its
    //    kind (mesh vs image).
    std::vector<Item> inputs;
    size_t depth = 0;
    if (!take_inputs(decl, m_stack, inputs, depth, &why))
        return error(cmd, why);
    // No silent NaN (docs/design.md §14): a non-finite input pixel is an error.
    for (size_t k = 0; k < inputs.size() && k < decl.inputs.size(); ++k) {
        if (!inputs[k].image)
            continue;
        const NonFiniteCount bad = find_non_finite(*inputs[k].image, {}, m_threads);
        if (bad)
            return error(cmd,
                "input '" + decl.inputs[k].name + "' ('" + inputs[k].source + "') has "
                    + describe_non_finite(bad, *inputs[k].image)
                    + "; NaN and infinite pixels are refused");
    }

    // 3. Run: inputs converted, exceptions caught, outputs tagged.
    RunOptions options;
    options.color = m_color.get();
    options.nthreads = m_threads;
    options.frame = m_frame;
    options.verbose = m_verbose;
    ProgressBar bar(decl.verb, ProgressBar::mode_for(m_verbose, m_quiet));
    options.progress = bar.callback();
    std::vector<Item> outputs;
    RunReport report;
    const bool ok = run_operator(op, std::move(inputs), params, options, outputs, report);
    bar.finish();
    for (const std::string& w : report.warnings)
        warning(cmd, w);
    if (m_verbose)
        for (const std::string& info : report.infos)
            std::fprintf(stderr, "%s : %s\n", cmd.c_str(), info.c_str());
    if (!ok)
        return error(cmd, report.error);
    // ... nor a non-finite result: it would reach a file without a word.
    for (size_t k = 0; k < outputs.size(); ++k) {
        const Item& out = outputs[k];
        const std::string name = k < decl.outputs.size() ? decl.outputs[k].name : "?";
        if (out.image) {
            const NonFiniteCount bad = find_non_finite(*out.image, {}, m_threads);
            if (bad)
                return error(cmd,
                    "internal error: output '" + name + "' has "
                        + describe_non_finite(bad, *out.image)
                        + " although its inputs are finite; nothing was written");
        } else if (out.meshes) {
            const NonFiniteCount bad = find_non_finite(*out.meshes);
            if (bad)
                return error(cmd,
                    "output '" + name + "' has " + describe_non_finite(bad, *out.meshes)
                        + " (a parameter too large for float?); nothing was written");
        }
    }

    // 4. The files it asked for (passes=): written as -o writes, staged with
    //    the command's outputs.
    for (const SideOutput& side : report.side_outputs) {
        const std::string side_cmd = cmd + ":" + side.param + "=" + side.path;
        if (side.item.image)
            if (const NonFiniteCount bad = find_non_finite(*side.item.image, {}, m_threads))
                return error(side_cmd,
                    "internal error: the file has " + describe_non_finite(bad, *side.item.image)
                        + "; nothing was written");
        if (!write_staged(side.item, side.path, {}, side_cmd))
            return false;
    }

    // 5. Pop the inputs, push the outputs.
    m_stack.resize(depth);
    for (Item& out : outputs)
        m_stack.push_back(std::move(out));
    m_modified_since_write = true;
    return true;
}

// ---------------------------------------------------------------------------
// Help
// ---------------------------------------------------------------------------

void
Tool::print_help() const
{
    std::printf("dfxtool -- DropletFX: ray-traced water droplets for photographs\n"
                "dfxtool %s, OpenImageIO %s, OpenColorIO %s\n\n"
                "Usage: dfxtool [filename|command]...\n\n"
                "Important usage tips:\n"
                "  * Arguments are read LEFT to RIGHT.\n"
                "  * Names of files (or of --label NAMEs) push onto the stack; commands start\n"
                "    with one or two dashes, pop their inputs and push their results.\n"
                "  * -o writes the top of the stack without popping it.\n"
                "  * Modifiers ride on a command: --verb:name=value:name2='a:b'.\n"
                "  * Colour inputs are converted to scene_linear on use; data inputs never are.\n",
        DFX_VERSION_STRING, OIIO_VERSION_STRING, OCIO_VERSION);
    const char* sections[] = { "General", "Reading", "Writing", "Metadata", "Colour", "Stack" };
    for (const char* section : sections) {
        std::printf("\n%s:\n", section);
        for (const Builtin& b : builtins())
            if (std::string(section) == b.section) {
                const std::string head = std::string(std::strlen(b.name) > 1 ? "--" : "-") + b.name
                    + (b.nargs ? std::string(" ") + b.args : "");
                std::printf("    %-28s %s\n", head.c_str(), help_with_modifiers(b).c_str());
            }
    }
    print_farm_help();
    std::printf("\nOperators (from plugins; dfxtool --help-op NAME for details):\n");
    for (const Operator* op : m_registry.operators()) {
        const OpDecl& d = op->decl();
        std::string head = "--" + d.verb;
        for (const auto& p : d.positional)
            head += " " + OIIO::Strutil::upper(p);
        std::vector<std::string> names;
        for (const auto& p : d.params)
            if (std::find(d.positional.begin(), d.positional.end(), p.name) == d.positional.end())
                names.push_back(p.name + "=");
        std::printf("    %-28s %s%s\n", head.c_str(), d.help.c_str(),
            names.empty() ? "" : (" (options: " + OIIO::Strutil::join(names, ", ") + ")").c_str());
    }
    std::printf("\nEnvironment:\n"
                "    DFX_PLUGIN_PATH              ':'-separated plugin folders, searched before\n"
                "                                 <prefix>/lib/dfx/plugins\n"
                "    OCIO                         colour config (after --colorconfig, before the "
                "bundled one)\n"
                "\nColour config: %s\n",
        ColorContext::bundled_config_path().c_str());
}

void
Tool::print_list_ops() const
{
    for (const Operator* op : m_registry.operators()) {
        const OpDecl& d = op->decl();
        std::printf("%-24s --%-14s %s\n%24s   from %s\n", d.name.c_str(), d.verb.c_str(),
            d.help.c_str(), "", m_registry.origin(op).c_str());
    }
    if (m_registry.operators().empty())
        std::printf(
            "(no operators found; plugin path: %s)\n", Registry::default_search_path().c_str());
}

bool
Tool::print_help_op(const std::string& name) const
{
    std::string key = name;
    while (!key.empty() && key[0] == '-')
        key.erase(0, 1);
    const Operator* op = m_registry.find_by_name(key);
    if (!op)
        op = m_registry.find_by_verb(key);
    if (!op) {
        const std::string hint = suggest(key);
        std::fprintf(stderr, "dfxtool ERROR: --help-op : no operator named '%s'%s\n", name.c_str(),
            hint.empty() ? "" : (". Did you mean " + hint + "?").c_str());
        return false;
    }
    const OpDecl& d = op->decl();
    std::printf("%s (--%s): %s\n", d.name.c_str(), d.verb.c_str(), d.help.c_str());
    std::printf("  from %s\n", m_registry.origin(op).c_str());
    if (!d.description.empty())
        std::printf("\n%s\n", d.description.c_str());
    std::printf("\nInputs (popped; the last is the top of the stack):\n");
    if (d.inputs.empty())
        std::printf("    (none)\n");
    for (const PortDesc& p : d.inputs)
        std::printf("    %-14s %-7s %s%s\n", p.name.c_str(), port_kind_name(p.kind).c_str(),
            p.help.c_str(), p.optional ? " (optional)" : "");
    std::printf("Outputs (pushed in this order):\n");
    for (const PortDesc& p : d.outputs)
        std::printf(
            "    %-14s %-7s %s\n", p.name.c_str(), port_kind_name(p.kind).c_str(), p.help.c_str());
    if (!d.positional.empty())
        std::printf("Arguments: %s\n", OIIO::Strutil::join(d.positional, " ").c_str());
    std::printf("Modifiers (--%s:name=value):\n", d.verb.c_str());
    if (d.params.empty())
        std::printf("    (none)\n");
    for (const ParamDesc& p : d.params)
        std::printf("    %-14s %-10s default %-10s %s%s\n", p.name.c_str(),
            param_type_name(p).c_str(), p.default_value.empty() ? "\"\"" : p.default_value.c_str(),
            p.help.c_str(), param_range_text(p).c_str());
    return true;
}

} // namespace

int
run(const std::vector<std::string>& args)
{
    if (is_farm_command(args)) // --farm, --farm-task, --farm-finish: farm.h
        return farm_main(args);
    Tool tool(args);
    return tool.main();
}

} // namespace dfx::tool
