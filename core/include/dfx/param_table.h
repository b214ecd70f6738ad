// SPDX-License-Identifier: Apache-2.0
// Parameters declared once (docs/adding-an-operator.md, "Parameters").
//
// An operator's parameters are the members of its Settings struct; the
// struct's default member initialisers are the defaults. A ParamTable binds
// each command-line name to its member, with a help line and a range:
//
//   struct HeightfieldSettings { float n = 4.0f; float sigma = 1.0f; ... };
//   const ParamTable<HeightfieldSettings>& heightfield_params()
//   {
//       static const auto table = ParamTable<HeightfieldSettings>()
//           .add("n", &HeightfieldSettings::n, "profile exponent", 0.05, 64)
//           .add("sigma", &HeightfieldSettings::sigma, "Gaussian sigma, pixels", 0, 50);
//       return table;
//   }
//
// From that one table come the OpDecl parameters (type from the member's
// type, default printed from Settings{}), hence `--help-op`, the host's value
// checks and its unknown-modifier warning, and parse(), which fills a
// Settings from what the user gave. There is no name to mistype in run().
//
// Member types and the declared type they get:
//   int, unsigned integers             Int      decimal digits only, within the
//                                               declared range and the member's type
//   float, double                      Float    single precision, as always:
//                                               a double member gets the float
//                                               nearest to the text
//   bool                               Bool     0/1, true/false, on/off, yes/no
//   std::string                        String
//   an enum, with its names            Enum
//   Imath::V2f/V2d/V3f/V3d,
//   std::array<float|double, N>        FloatList of that many values
//   std::optional<any of these>        the same; unset (printed "") when not
//                                      given: "take it from the inputs"
#pragma once

#include <array>
#include <functional>
#include <initializer_list>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <Imath/ImathVec.h>

#include <dfx/operator.h>

namespace dfx {

// Text ↔ value, shared with Params (operator.cpp).
namespace param_text {
/// A finite number, the whole text (spaces around it allowed).
bool parse_number(const std::string& text, double& value);
/// A decimal integer, the whole text: optional sign, digits only (no "2.5",
/// "1e3", "0x10"), within the range of long long.
bool parse_integer(const std::string& text, long long& value);
bool parse_bool(const std::string& text, bool& value);
/// "a, b ,c" → {"a", "b", "c"}.
std::vector<std::string> split_list(const std::string& text);
/// Shortest text that reads back as the same float / double ("0.45", "4000000", "1e-6").
std::string format_float(float value);
std::string format_double(double value);
} // namespace param_text

/// How a member type reads and prints (see the table in the file comment).
template <class T, class Enable = void> struct ParamCodec;

template <class T>
struct ParamCodec<T, std::enable_if_t<std::is_integral_v<T> && !std::is_same_v<T, bool>>> {
    static constexpr ParamType type = ParamType::Int;
    static constexpr int list_size = 0;
    static bool parse(const std::string& text, T& out)
    {
        long long v = 0;
        if (!param_text::parse_integer(text, v))
            return false;
        // Within the member's type: no silent wrap of 5000000000 into an int.
        if constexpr (std::is_unsigned_v<T>) {
            if (v < 0 || static_cast<unsigned long long>(v) > std::numeric_limits<T>::max())
                return false;
        } else if (v < static_cast<long long>(std::numeric_limits<T>::min())
            || v > static_cast<long long>(std::numeric_limits<T>::max())) {
            return false;
        }
        out = static_cast<T>(v);
        return true;
    }
    static std::string format(const T& v) { return std::to_string(v); }
};

template <class T> struct ParamCodec<T, std::enable_if_t<std::is_floating_point_v<T>>> {
    static constexpr ParamType type = ParamType::Float;
    static constexpr int list_size = 0;
    static bool parse(const std::string& text, T& out)
    {
        double v = 0;
        if (!param_text::parse_number(text, v))
            return false;
        out = T(float(v)); // single precision, as Params::get_float always read it
        return true;
    }
    static std::string format(const T& v)
    {
        return std::is_same_v<T, float> ? param_text::format_float(float(v))
                                        : param_text::format_double(double(v));
    }
};

template <> struct ParamCodec<bool> {
    static constexpr ParamType type = ParamType::Bool;
    static constexpr int list_size = 0;
    static bool parse(const std::string& text, bool& out)
    {
        return param_text::parse_bool(text, out);
    }
    static std::string format(const bool& v) { return v ? "1" : "0"; }
};

template <> struct ParamCodec<std::string> {
    static constexpr ParamType type = ParamType::String;
    static constexpr int list_size = 0;
    static bool parse(const std::string& text, std::string& out)
    {
        out = text;
        return true;
    }
    static std::string format(const std::string& v) { return v; }
};

/// Fixed-size lists of numbers: read component by component as floats.
template <class V, class Component, int N> struct ParamListCodec {
    static constexpr ParamType type = ParamType::FloatList;
    static constexpr int list_size = N;
    static bool parse(const std::string& text, V& out)
    {
        const std::vector<std::string> parts = param_text::split_list(text);
        if (int(parts.size()) != N)
            return false;
        for (int k = 0; k < N; ++k) {
            double v = 0;
            if (!param_text::parse_number(parts[size_t(k)], v))
                return false;
            out[k] = Component(float(v));
        }
        return true;
    }
    static std::string format(const V& v)
    {
        std::string out;
        for (int k = 0; k < N; ++k)
            out += (k ? "," : "") + ParamCodec<Component>::format(v[k]);
        return out;
    }
};
template <class T> struct ParamCodec<Imath::Vec2<T>> : ParamListCodec<Imath::Vec2<T>, T, 2> {
};
template <class T> struct ParamCodec<Imath::Vec3<T>> : ParamListCodec<Imath::Vec3<T>, T, 3> {
};
template <class T, size_t N>
struct ParamCodec<std::array<T, N>> : ParamListCodec<std::array<T, N>, T, int(N)> {
};

/// Unset when not given (printed as ""): the operator takes the value from
/// its inputs' metadata or another parameter.
template <class T> struct ParamCodec<std::optional<T>> {
    static constexpr ParamType type = ParamCodec<T>::type;
    static constexpr int list_size = ParamCodec<T>::list_size;
    static bool parse(const std::string& text, std::optional<T>& out)
    {
        T v {};
        if (!ParamCodec<T>::parse(text, v))
            return false;
        out = v;
        return true;
    }
    static std::string format(const std::optional<T>& v)
    {
        return v ? ParamCodec<T>::format(*v) : std::string();
    }
};

/// The enum type of an enum member (or of an optional one).
template <class M> struct ParamEnumOf {
    using type = M;
};
template <class E> struct ParamEnumOf<std::optional<E>> {
    using type = E;
};

template <class Settings> class ParamTable {
public:
    static constexpr double k_inf = std::numeric_limits<double>::infinity();

    /// A parameter bound to `member`; its default is Settings{}.*member.
    template <class T>
    ParamTable& add(const char* name, T Settings::*member, const char* help,
        double min_value = -k_inf, double max_value = k_inf)
    {
        using Codec = ParamCodec<T>;
        add_entry(
            describe<Codec>(name, help, min_value, max_value),
            [member](
                const std::string& text, Settings& s) { return Codec::parse(text, s.*member); },
            [member](const Settings& s) { return Codec::format(s.*member); });
        return *this;
    }

    /// A parameter bound to a member of a member struct (settings shared with
    /// a building block the operator hands on unchanged; tests/core/params_test.cpp).
    template <class Outer, class T>
    ParamTable& add(const char* name, Outer Settings::*outer, T Outer::*member, const char* help,
        double min_value = -k_inf, double max_value = k_inf)
    {
        using Codec = ParamCodec<T>;
        add_entry(
            describe<Codec>(name, help, min_value, max_value),
            [outer, member](const std::string& text, Settings& s) {
                return Codec::parse(text, (s.*outer).*member);
            },
            [outer, member](const Settings& s) { return Codec::format((s.*outer).*member); });
        return *this;
    }

    /// An enum parameter (or an optional one), with the name of each value;
    /// several names may share a value (the first is the one printed).
    template <class Member, class E = typename ParamEnumOf<Member>::type>
    ParamTable& add(const char* name, Member Settings::*member,
        std::initializer_list<std::pair<const char*, typename ParamEnumOf<Member>::type>> choices,
        const char* help)
    {
        static_assert(std::is_enum_v<E>, "choices name the values of an enum");
        static_assert(std::is_same_v<Member, E> || std::is_same_v<Member, std::optional<E>>,
            "an enum parameter binds a member of that enum type (or an optional)");
        ParamDesc d;
        d.name = name;
        d.type = ParamType::Enum;
        d.help = help;
        std::vector<std::pair<std::string, E>> names;
        for (const auto& c : choices) {
            d.choices.emplace_back(c.first);
            names.emplace_back(c.first, c.second);
        }
        add_entry(
            std::move(d),
            [member, names](const std::string& text, Settings& s) {
                for (const auto& [n, value] : names)
                    if (n == text) {
                        s.*member = value;
                        return true;
                    }
                return false;
            },
            [member, names](const Settings& s) {
                E value {};
                if constexpr (std::is_same_v<Member, std::optional<E>>) {
                    if (!(s.*member))
                        return std::string();
                    value = *(s.*member);
                } else {
                    value = s.*member;
                }
                for (const auto& [n, v] : names)
                    if (v == value)
                        return n;
                return std::string("?");
            });
        return *this;
    }

    /// The declaration of every parameter, defaults printed from Settings{}.
    std::vector<ParamDesc> declarations() const
    {
        const Settings defaults {};
        std::vector<ParamDesc> out;
        for (const Entry& e : m_entries) {
            out.push_back(e.desc);
            out.back().default_value = e.show(defaults);
        }
        return out;
    }

    /// Fill `settings` from Settings{} and the values the user gave (already
    /// checked against the declaration by Params::set). A parameter not given
    /// keeps its default: the same value its printed default reads back as.
    bool parse(const Params& params, Settings& settings, std::string* error = nullptr) const
    {
        const Settings defaults {};
        settings = defaults;
        for (const Entry& e : m_entries) {
            auto it = params.given().find(e.desc.name);
            const std::string text = it != params.given().end() ? it->second : e.show(defaults);
            if (it == params.given().end() && text.empty())
                continue; // an unset optional, or an empty string
            if (!e.assign(text, settings)) {
                if (error)
                    *error = "parameter '" + e.desc.name + "': cannot read '" + text + "'";
                return false;
            }
        }
        return true;
    }

    /// The same for run(): a failure fails `ctx` with the reason.
    bool parse(const Params& params, Settings& settings, OpContext& ctx) const
    {
        std::string why;
        return parse(params, settings, &why) || ctx.fail(why);
    }

    /// Names, in declaration order.
    std::vector<std::string> names() const
    {
        std::vector<std::string> out;
        for (const Entry& e : m_entries)
            out.push_back(e.desc.name);
        return out;
    }

private:
    struct Entry {
        ParamDesc desc;
        std::function<bool(const std::string&, Settings&)> assign;
        std::function<std::string(const Settings&)> show;
    };

    template <class Codec>
    static ParamDesc describe(const char* name, const char* help, double lo, double hi)
    {
        ParamDesc d;
        d.name = name;
        d.type = Codec::type;
        d.help = help;
        d.min_value = lo;
        d.max_value = hi;
        d.list_size = Codec::list_size;
        return d;
    }
    // A name declared twice shows in the declaration twice, and the registry
    // refuses such an operator with a message (Registry::add).
    void add_entry(ParamDesc desc, std::function<bool(const std::string&, Settings&)> assign,
        std::function<std::string(const Settings&)> show)
    {
        m_entries.push_back({ std::move(desc), std::move(assign), std::move(show) });
    }

    std::vector<Entry> m_entries;
};

} // namespace dfx
