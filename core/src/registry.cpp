// SPDX-License-Identifier: Apache-2.0
#include <dfx/registry.h>

#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <map>

#include <OpenImageIO/strutil.h>

#include <dfx/paths.h>
#include <dfx/plugin.h>

namespace fs = std::filesystem;

namespace dfx {

struct Registry::Impl {
    std::vector<const Operator*> ops;
    std::map<const Operator*, std::string> origins;
    std::vector<void*> handles; // the loaded modules, open until the process ends
    std::vector<std::string> warnings;
};

Registry::Registry()
    : m_impl(new Impl)
{
}

Registry::~Registry()
{
    // The modules stay loaded until the process ends, as Python keeps its
    // extension modules: the libraries they pulled in (Embree, TBB) may still
    // run thread-local destructors and exit handlers, and LeakSanitizer's scan
    // at exit reads their thread-local storage — after a dlclose it died on
    // unmapped memory. Modules refused at load are closed there and then.
    m_impl->ops.clear();
}

bool
Registry::add(const Operator* op, const std::string& origin)
{
    if (!op)
        return false;
    const OpDecl& d = op->decl();
    for (size_t i = 0; i < d.params.size(); ++i)
        for (size_t j = 0; j < i; ++j)
            if (d.params[i].name == d.params[j].name) {
                m_impl->warnings.push_back(origin + ": operator " + d.name + " declares the "
                    + "parameter '" + d.params[i].name + "' twice; ignoring the operator");
                return false;
            }
    for (const Operator* existing : m_impl->ops) {
        if (existing->decl().name == d.name || existing->decl().verb == d.verb) {
            const std::string first = m_impl->origins[existing];
            // The same plugin file found again later on the path: the first wins.
            if (fs::path(first).filename() != fs::path(origin).filename())
                m_impl->warnings.push_back(origin + ": operator " + d.name + " (--" + d.verb
                    + ") is already provided by " + first + "; ignoring this one");
            return false;
        }
    }
    m_impl->ops.push_back(op);
    m_impl->origins[op] = origin;
    return true;
}

int
Registry::load_plugins(const std::string& search_path)
{
    int added = 0;
    for (auto& dir_sv : OIIO::Strutil::splitsv(search_path, ":")) {
        const fs::path dir { std::string(dir_sv) };
        std::error_code ec;
        if (dir.empty() || !fs::is_directory(dir, ec))
            continue;
        std::vector<fs::path> files;
        for (const auto& entry : fs::directory_iterator(dir, ec))
            if (entry.path().extension() == ".so")
                files.push_back(entry.path());
        std::sort(files.begin(), files.end());
        for (const fs::path& file : files) {
            const std::string name = file.string();
            void* handle = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
            if (!handle) {
                const char* why = dlerror();
                m_impl->warnings.push_back(name + ": not loaded as a plugin ("
                    + (why ? std::string(why) : "unknown reason") + ")");
                continue;
            }
            // Version first: only a matching ABI may have its entry point called.
            const int* version = static_cast<const int*>(dlsym(handle, "dfx_plugin_abi_version"));
            using EntryFn = const PluginEntry* (*)();
            auto entry = reinterpret_cast<EntryFn>(dlsym(handle, "dfx_plugin_entry"));
            if (!version || !entry) {
                m_impl->warnings.push_back(name + ": not a DropletFX plugin (no "
                    + std::string(!version ? "dfx_plugin_abi_version" : "dfx_plugin_entry")
                    + " symbol)");
                dlclose(handle);
                continue;
            }
            if (*version != DFX_PLUGIN_ABI_VERSION) {
                m_impl->warnings.push_back(name + ": plugin ABI version " + std::to_string(*version)
                    + ", this dfxtool needs " + std::to_string(DFX_PLUGIN_ABI_VERSION)
                    + "; rebuild the plugin");
                dlclose(handle);
                continue;
            }
            const PluginEntry* e = entry();
            if (!e || e->abi_version != DFX_PLUGIN_ABI_VERSION || e->operator_count < 0) {
                m_impl->warnings.push_back(name + ": plugin entry point returned no operators");
                dlclose(handle);
                continue;
            }
            int from_this = 0;
            for (int i = 0; i < e->operator_count; ++i)
                from_this += add(e->operators[i], name) ? 1 : 0;
            added += from_this;
            m_impl->handles.push_back(handle);
        }
    }
    return added;
}

std::string
Registry::default_search_path()
{
    std::string path;
    if (const char* env = std::getenv("DFX_PLUGIN_PATH"))
        path = env;
    const std::string prefix = install_prefix();
    if (!prefix.empty())
        path += (path.empty() ? "" : ":") + (fs::path(prefix) / "lib" / "dfx" / "plugins").string();
    return path;
}

const Operator*
Registry::find_by_verb(const std::string& verb) const
{
    for (const Operator* op : m_impl->ops)
        if (op->decl().verb == verb)
            return op;
    return nullptr;
}

const Operator*
Registry::find_by_name(const std::string& name) const
{
    for (const Operator* op : m_impl->ops)
        if (op->decl().name == name || OIIO::Strutil::iequals(op->decl().name, name))
            return op;
    return nullptr;
}

std::string
Registry::origin(const Operator* op) const
{
    auto it = m_impl->origins.find(op);
    return it == m_impl->origins.end() ? std::string() : it->second;
}

std::vector<const Operator*>
Registry::operators() const
{
    std::vector<const Operator*> ops = m_impl->ops;
    std::sort(ops.begin(), ops.end(),
        [](const Operator* a, const Operator* b) { return a->decl().name < b->decl().name; });
    return ops;
}

std::vector<std::string>
Registry::take_warnings()
{
    std::vector<std::string> w;
    w.swap(m_impl->warnings);
    return w;
}

int
edit_distance(const std::string& a, const std::string& b)
{
    std::vector<int> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j)
        row[j] = int(j);
    for (size_t i = 1; i <= a.size(); ++i) {
        int diagonal = row[0];
        row[0] = int(i);
        for (size_t j = 1; j <= b.size(); ++j) {
            const int up = row[j];
            row[j] = std::min(
                { row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1) });
            diagonal = up;
        }
    }
    return row[b.size()];
}

} // namespace dfx
