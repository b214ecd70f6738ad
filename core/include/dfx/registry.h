// SPDX-License-Identifier: Apache-2.0
// The operator registry: plugins found on DFX_PLUGIN_PATH, then the build or
// install plugin folder, plus operators added directly (tests).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <dfx/operator.h>

namespace dfx {

class Registry {
public:
    Registry();
    ~Registry();
    Registry(const Registry&) = delete;
    Registry& operator=(const Registry&) = delete;

    /// Add an operator that lives in this process (tests, built-ins).
    /// Returns false (and a warning) when its name or verb is taken.
    bool add(const Operator* op, const std::string& origin = "built-in");

    /// Load every `*.so` in the given folders (a ':'-separated list, searched
    /// in order). A file that cannot be loaded, lacks the entry point or has
    /// another ABI version adds one warning naming the file and the reason;
    /// loading carries on. Returns the number of operators added.
    int load_plugins(const std::string& search_path);

    /// The folders searched by default: $DFX_PLUGIN_PATH, then
    /// <prefix>/lib/dfx/plugins, the prefix being where libdfx is (dfx/paths.h).
    static std::string default_search_path();

    const Operator* find_by_verb(const std::string& verb) const;
    const Operator* find_by_name(const std::string& name) const;
    /// Where an operator came from (plugin file path or "built-in").
    std::string origin(const Operator* op) const;
    std::vector<const Operator*> operators() const; ///< sorted by name

    /// Warnings collected while loading; cleared by the call.
    std::vector<std::string> take_warnings();

private:
    struct Impl;
    std::unique_ptr<Impl> m_impl;
};

/// Levenshtein distance, for "did you mean" suggestions.
int edit_distance(const std::string& a, const std::string& b);

} // namespace dfx
