// SPDX-License-Identifier: Apache-2.0
#include <dfx/metadata.h>

#include <cstdlib>

#include <OpenImageIO/strutil.h>

namespace dfx {

void
set_float_array(OIIO::ImageSpec& spec, const std::string& name, const std::vector<float>& values)
{
    if (values.size() == 1)
        spec.attribute(name, values[0]);
    else
        spec.attribute(
            name, OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, int(values.size())), values.data());
}

bool
get_float_array(
    const OIIO::ImageSpec& spec, const std::string& name, std::vector<float>& values, size_t count)
{
    const OIIO::ParamValue* p = spec.find_attribute(name);
    if (!p)
        return false;
    std::vector<float> out;
    const OIIO::TypeDesc t = p->type();
    if (t.basetype == OIIO::TypeDesc::FLOAT) {
        const float* data = static_cast<const float*>(p->data());
        out.assign(data, data + t.numelements() * t.aggregate * p->nvalues());
    } else if (t.basetype == OIIO::TypeDesc::DOUBLE) {
        const double* data = static_cast<const double*>(p->data());
        for (size_t i = 0; i < t.numelements() * t.aggregate * p->nvalues(); ++i)
            out.push_back(float(data[i]));
    } else if (t.basetype == OIIO::TypeDesc::INT) {
        const int* data = static_cast<const int*>(p->data());
        for (size_t i = 0; i < t.numelements() * t.aggregate * p->nvalues(); ++i)
            out.push_back(float(data[i]));
    } else if (t == OIIO::TypeString) {
        std::string text = p->get_string();
        for (char& c : text)
            if (c == ',' || c == '(' || c == ')' || c == '[' || c == ']')
                c = ' ';
        for (auto& piece : OIIO::Strutil::splitsv(text)) {
            char* end = nullptr;
            std::string s(piece);
            const float v = std::strtof(s.c_str(), &end);
            if (!end || *end != '\0')
                return false;
            out.push_back(v);
        }
    } else {
        return false;
    }
    if (count && out.size() != count)
        return false;
    values = std::move(out);
    return true;
}

void
copy_dfx_metadata(OIIO::ImageSpec& dst, const OIIO::ImageSpec& src)
{
    for (const OIIO::ParamValue& p : src.extra_attribs)
        if (OIIO::Strutil::starts_with(p.name().string(), "dfx:"))
            dst.attribute(p.name().string(), p.type(), p.data());
}

} // namespace dfx
