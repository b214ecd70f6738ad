// SPDX-License-Identifier: Apache-2.0
// Issue 17 in the core: checked integers, the memory budget, NaN scans, frame
// ranges that cannot overflow, and the output commit (no-replace renames,
// staged outputs, stale temporaries), against hand-worked cases.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <zlib.h>

#include <dfx/budget.h>
#include <dfx/color.h>
#include <dfx/finite.h>
#include <dfx/image_io.h>
#include <dfx/output_commit.h>
#include <dfx/param_table.h>

#include "dfxtool.h"

using namespace dfx;
namespace fs = std::filesystem;

namespace {

std::string
read_text(const fs::path& p)
{
    std::ifstream f(p);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void
write_text(const fs::path& p, const std::string& text)
{
    std::ofstream(p) << text;
}

struct TempDir {
    fs::path path;
    TempDir()
    {
        char tmpl[] = "/tmp/dfx_hardening_XXXXXX";
        path = mkdtemp(tmpl);
    }
    ~TempDir()
    {
        std::error_code ec;
        fs::remove_all(path, ec);
    }
};

/// The budget is process-wide: each test that sets it restores the default.
struct BudgetGuard {
    ~BudgetGuard() { set_memory_budget(0); }
};

} // namespace

TEST(CheckedIntegers, WholeTextDigitsOnlyWithinLongLong)
{
    long long v = 0;
    EXPECT_TRUE(param_text::parse_integer(" -42 ", v));
    EXPECT_EQ(v, -42);
    EXPECT_TRUE(param_text::parse_integer("+7", v));
    EXPECT_EQ(v, 7);
    EXPECT_TRUE(param_text::parse_integer("9223372036854775807", v));
    EXPECT_EQ(v, std::numeric_limits<long long>::max());
    for (const char* bad : { "", "-", "2.5", "1e3", "0x10", "12abc", "9223372036854775808", "inf" })
        EXPECT_FALSE(param_text::parse_integer(bad, v)) << bad;
}

TEST(CheckedIntegers, IntMembersRefuseFractionsAndValuesBeyondTheirType)
{
    int i = 0;
    EXPECT_TRUE(ParamCodec<int>::parse("2147483647", i));
    EXPECT_EQ(i, 2147483647);
    EXPECT_FALSE(ParamCodec<int>::parse("2147483648", i)); // no wrap to -2147483648
    EXPECT_FALSE(ParamCodec<int>::parse("2.5", i)); // no silent 2
    unsigned char u = 0;
    EXPECT_FALSE(ParamCodec<unsigned char>::parse("256", u));
    EXPECT_FALSE(ParamCodec<unsigned char>::parse("-1", u));
    size_t s = 0;
    EXPECT_TRUE(ParamCodec<size_t>::parse("5000000000", s));
    EXPECT_EQ(s, 5000000000u);

    OpDecl d;
    d.params = { { "n", ParamType::Int, "4", "levels", 1, 64 } };
    Params p(&d);
    std::string why;
    EXPECT_FALSE(p.set("n", "2.5", &why));
    EXPECT_EQ(why, "'n' must be an integer, got '2.5'");
    EXPECT_FALSE(p.set("n", "99999999999999999999", &why));
    EXPECT_EQ(why, "'n' must be an integer, got '99999999999999999999'");
    EXPECT_FALSE(p.set("n", "65", &why));
    EXPECT_NE(why.find("'n' = 65 is outside"), std::string::npos) << why;
}

TEST(MemoryBudget, SizesAndTheCheckNameTheInputAndTheEstimate)
{
    BudgetGuard guard;
    std::uint64_t b = 0;
    EXPECT_TRUE(parse_memory_size("512M", b));
    EXPECT_EQ(b, 512ull << 20);
    EXPECT_TRUE(parse_memory_size("1.5G", b));
    EXPECT_EQ(b, 3ull << 29);
    EXPECT_TRUE(parse_memory_size("4096kib", b));
    EXPECT_EQ(b, 4ull << 20);
    EXPECT_TRUE(parse_memory_size("1000", b));
    EXPECT_EQ(b, 1000u);
    for (const char* bad : { "", "abc", "-1G", "1e400", "inf", "nan", "1X", "G", "1e30T" })
        EXPECT_FALSE(parse_memory_size(bad, b)) << bad;

    EXPECT_GT(default_memory_budget(), 0u);
    EXPECT_EQ(memory_budget(), default_memory_budget());
    set_memory_budget(1 << 20, "--maxmem 1M");
    std::string why;
    EXPECT_TRUE(check_memory(1 << 20, "x", &why));
    EXPECT_FALSE(check_memory((1 << 20) + 1.0, "'big.tif' (100x100)", &why));
    EXPECT_EQ(why,
        "'big.tif' (100x100) would need 1.00 MiB, more than the memory budget of 1.00 MiB "
        "(--maxmem 1M)");
    // Products of hostile sizes are doubles: no overflow, and NaN is refused.
    EXPECT_FALSE(check_memory(1e6 * 1e6 * 1e6 * 16, "huge", &why));
    EXPECT_FALSE(check_memory(std::numeric_limits<double>::quiet_NaN(), "nan", &why));
}

TEST(MemoryBudget, ImageHeadersAreCheckedBeforeAnyPixelIsRead)
{
    BudgetGuard guard;
    TempDir dir;
    const std::string path = (dir.path / "a.exr").string();
    OIIO::ImageBuf image(OIIO::ImageSpec(64, 32, 3, OIIO::TypeFloat));
    ASSERT_TRUE(image.write(path));
    std::string why;
    EXPECT_TRUE(check_image_header(path, &why)) << why;
    set_memory_budget(64 * 32 * 3 * 8 - 1, "test");
    EXPECT_FALSE(check_image_header(path, &why));
    EXPECT_NE(why.find("reading '" + path + "' (64x32, 3 channels, as float) would need 48.0 KiB"),
        std::string::npos)
        << why;
}

TEST(InputFiles, AFileRewrittenSinceItWasReadIsReadAtItsNewSize)
{
    // OIIO's ImageCache remembers headers by file name; reading a file that
    // was replaced by a larger one must not use the old size (it overflowed
    // the pixel buffer: found by fuzz_image_input, which reuses one path).
    TempDir dir;
    const std::string path = (dir.path / "same.jpg").string();
    auto color = ColorContext::create("", nullptr);
    ASSERT_TRUE(color);
    for (const int width : { 8, 2056, 16 }) {
        OIIO::ImageBuf image(OIIO::ImageSpec(width, 4, 3, OIIO::TypeUInt8));
        const float grey[] = { 0.5f, 0.5f, 0.5f };
        OIIO::ImageBufAlgo::fill(image, grey);
        // Written elsewhere and copied over: ImageBuf::write would itself
        // tell the cache (another tool or a plain copy does not).
        const std::string source = (dir.path / ("w" + std::to_string(width) + ".jpg")).string();
        ASSERT_TRUE(image.write(source));
        fs::copy_file(source, path, fs::copy_options::overwrite_existing);
        Item item;
        std::string why;
        ASSERT_TRUE(read_item(path, *color, "", item, &why)) << why;
        EXPECT_EQ(item.image->spec().width, width);
        float pixel[3] = {};
        item.image->getpixel(width - 1, 3, pixel, 3);
        EXPECT_NEAR(pixel[0], 128.0f / 255.0f, 1.0f / 255.0f); // sRGB-encoded 0.5, JPEG
    }
}

TEST(InputFiles, APngChunkLongerThanTheFileIsRefusedBeforeLibpngAllocatesIt)
{
    // A valid PNG with a text chunk declaring 2 GiB spliced in after IHDR
    // (signature 8 bytes + IHDR 25): libpng would allocate and zero the whole
    // length inside the header read (seconds, gigabytes) before finding the
    // data missing.
    TempDir dir;
    const std::string valid = (dir.path / "valid.png").string();
    OIIO::ImageBuf image(OIIO::ImageSpec(8, 4, 3, OIIO::TypeUInt8));
    ASSERT_TRUE(image.write(valid));
    std::string bytes = read_text(valid);
    std::string why;
    EXPECT_TRUE(check_image_header(valid, &why)) << why;
    const std::string chunk("\x7f\xff\xff\xf0tEXtabc", 11);
    bytes.insert(33, chunk);
    const std::string bomb = (dir.path / "bomb.png").string();
    write_text(bomb, bytes);
    EXPECT_FALSE(check_image_header(bomb, &why));
    EXPECT_NE(why.find("cannot read '" + bomb
                  + "': the PNG chunk 'tEXt' at byte 33 declares "
                    "2147483632 bytes but the file has "),
        std::string::npos)
        << why;
}

TEST(InputFiles, APngWhoseRowsStopHalfWayIsAnErrorAndLeaksNothingOfOurs)
{
    // Every chunk whole (lengths and CRCs right, so the chunk walk lets it
    // pass) but the IDAT data cut to half: libpng runs out of image data in
    // the row reads and reports it through OIIO's error path. Under the
    // sanitizer build LeakSanitizer checks this test (scripts/sanitizers/
    // lsan.supp names the one allocation OIIO 2.4 itself loses there).
    TempDir dir;
    const std::string full = (dir.path / "full.png").string();
    OIIO::ImageBuf image(OIIO::ImageSpec(256, 256, 3, OIIO::TypeUInt8));
    const float top[3] = { 0, 0, 0 }, bottom[3] = { 1, 1, 1 };
    ASSERT_TRUE(OIIO::ImageBufAlgo::fill(image, top, bottom));
    ASSERT_TRUE(image.write(full));
    const std::string d = read_text(full);
    std::string out = d.substr(0, 8);
    for (size_t i = 8; i + 12 <= d.size();) {
        const auto byte = [&](size_t k) { return uint32_t(uint8_t(d[k])); };
        const uint32_t n = byte(i) << 24 | byte(i + 1) << 16 | byte(i + 2) << 8 | byte(i + 3);
        const std::string kind = d.substr(i + 4, 4);
        std::string data = d.substr(i + 8, n);
        if (kind == "IDAT")
            data.resize(data.size() / 2);
        const std::string sealed = kind + data;
        const uint32_t crc = uint32_t(
            crc32(0L, reinterpret_cast<const Bytef*>(sealed.data()), uInt(sealed.size())));
        const auto put32 = [&out](uint32_t v) {
            const char b[4] = { char(v >> 24), char(v >> 16), char(v >> 8), char(v) };
            out.append(b, 4);
        };
        put32(uint32_t(data.size()));
        out += sealed;
        put32(crc);
        i += 12 + n;
    }
    const std::string cut = (dir.path / "short_rows.png").string();
    write_text(cut, out);
    std::string why;
    EXPECT_TRUE(check_image_header(cut, &why)) << why; // the header is whole
    std::string config_error;
    auto color = ColorContext::create("", &config_error);
    ASSERT_TRUE(color) << config_error;
    Item item;
    EXPECT_FALSE(read_item(cut, *color, "", item, &why));
    EXPECT_NE(why.find("cannot read '" + cut + "': PNG read error: Not enough image data"),
        std::string::npos)
        << why;
    EXPECT_TRUE(read_item(full, *color, "", item, &why)) << why;
}

TEST(InputFiles, APngCutAtOrInsideAChunkHeaderIsRefusedByTheChunkWalk)
{
    // Cut where libpng's read callback would hit the end of the file (in
    // the signature's wake, inside a chunk header, at a chunk boundary before
    // IEND): OIIO 2.4 loses an error string when libpng jumps out of that
    // callback (LeakSanitizer found it by fuzzing), so the walk refuses these
    // files before libpng opens them.
    TempDir dir;
    const std::string full = (dir.path / "full.png").string();
    ASSERT_TRUE(OIIO::ImageBuf(OIIO::ImageSpec(8, 4, 3, OIIO::TypeUInt8)).write(full));
    const std::string d = read_text(full);
    ASSERT_EQ(d.substr(d.size() - 8, 4), "IEND");
    const struct {
        size_t keep;
        std::string expected;
    } cases[] = {
        { 12, "the PNG ends after its signature (truncated)" },
        { 8, "the PNG ends after its signature (truncated)" },
        { 33 + 4, "the PNG ends inside a chunk header at byte 33 (truncated)" },
        { d.size() - 12,
            "the PNG has no IEND chunk after byte " + std::to_string(d.size() - 12)
                + " (truncated)" },
    };
    for (const auto& c : cases) {
        const std::string cut = (dir.path / ("cut" + std::to_string(c.keep) + ".png")).string();
        write_text(cut, d.substr(0, c.keep));
        std::string why;
        EXPECT_FALSE(check_image_header(cut, &why)) << c.keep;
        EXPECT_EQ(why, "cannot read '" + cut + "': " + c.expected);
    }
    std::string why;
    EXPECT_TRUE(check_image_header(full, &why)) << why;
}

TEST(InputFiles, AnExrAttributeLongerThanTheFileIsRefusedBeforeOpenExrAllocatesIt)
{
    TempDir dir;
    // Valid files pass: one part, and two parts (a multi-part header list).
    const std::string single = (dir.path / "single.exr").string();
    OIIO::ImageBuf image(OIIO::ImageSpec(8, 4, 3, OIIO::TypeHalf));
    image.specmod().attribute("dfx:note", "an attribute of our own");
    ASSERT_TRUE(image.write(single));
    const std::string multi = (dir.path / "multi.exr").string();
    {
        auto out = OIIO::ImageOutput::create(multi);
        ASSERT_TRUE(out && out->supports("multiimage"));
        OIIO::ImageSpec specs[2] = { OIIO::ImageSpec(8, 4, 3, OIIO::TypeHalf),
            OIIO::ImageSpec(8, 4, 1, OIIO::TypeFloat) }; // parts share the display window
        specs[0].attribute("name", "beauty"), specs[1].attribute("name", "mask");
        ASSERT_TRUE(out->open(multi, 2, specs)) << out->geterror();
        std::vector<float> pixels(8 * 4 * 3, 0.25f);
        ASSERT_TRUE(out->write_image(OIIO::TypeFloat, pixels.data()));
        ASSERT_TRUE(out->open(multi, specs[1], OIIO::ImageOutput::AppendSubimage));
        ASSERT_TRUE(out->write_image(OIIO::TypeFloat, pixels.data()));
        ASSERT_TRUE(out->close());
    }
    std::string why;
    EXPECT_TRUE(check_image_header(single, &why)) << why;
    EXPECT_TRUE(check_image_header(multi, &why)) << why;
    // The size field of the "compression" attribute (name\0type\0size) patched
    // to 2^31 - 16: OpenEXR would allocate that before finding the file short.
    std::string bytes = read_text(single);
    const std::string key("compression\0compression\0", 24);
    const size_t at = bytes.find(key);
    ASSERT_NE(at, std::string::npos);
    bytes.replace(at + key.size(), 4, std::string("\xf0\xff\xff\x7f", 4));
    const std::string bomb = (dir.path / "bomb.exr").string();
    write_text(bomb, bytes);
    EXPECT_FALSE(check_image_header(bomb, &why));
    EXPECT_NE(why.find("cannot read '" + bomb
                  + "': the OpenEXR attribute 'compression' "
                    "(compression) declares 2147483632 bytes but the file has "),
        std::string::npos)
        << why;
}

// OpenEXR reads a value of a type it knows by its type and goes on where its reader
// stopped, whatever size the attribute declares (the image fuzzer's find). Oracle:
// the channel list of a 3-channel file takes 3 × (2 + 16) + 1 = 55 bytes; declared 11
// bytes longer, with an "attribute" of 2^31 − 65536 bytes hidden in those 11 (where
// OpenEXR would read next and allocate), the header is refused by name.
TEST(InputFiles, AnExrValueWhoseDeclaredSizeIsNotWhatItsTypeTakesIsRefused)
{
    TempDir dir;
    const std::string good = (dir.path / "good.exr").string();
    OIIO::ImageBuf image(OIIO::ImageSpec(8, 4, 3, OIIO::TypeHalf));
    ASSERT_TRUE(image.write(good));
    std::string why;
    EXPECT_TRUE(check_image_header(good, &why)) << why;
    std::string bytes = read_text(good);
    const std::string key("channels\0chlist\0", 16);
    const size_t at = bytes.find(key);
    ASSERT_NE(at, std::string::npos);
    ASSERT_EQ(bytes.substr(at + key.size(), 4), std::string("\x37\0\0\0", 4)); // 55
    bytes.replace(at + key.size(), 4, std::string("\x42\0\0\0", 4)); // 66
    bytes.insert(at + key.size() + 4 + 55, std::string("x\0blob\0\0\0\xff\x7f", 11));
    const std::string hidden = (dir.path / "hidden.exr").string();
    write_text(hidden, bytes);
    EXPECT_FALSE(check_image_header(hidden, &why));
    EXPECT_NE(why.find("cannot read '" + hidden
                  + "': the OpenEXR attribute 'channels' (chlist) declares 66 bytes but its "
                    "value takes 55 (corrupt)"),
        std::string::npos)
        << why;

    // A string vector ("a", "bb", "ccc": 3 × 4 + 6 = 18 bytes) reads; its first
    // length patched to 2^31 − 1 runs past the value and is refused.
    const std::string strings = (dir.path / "strings.exr").string();
    const char* values[] = { "a", "bb", "ccc" };
    image.specmod().attribute("dfx:strings", OIIO::TypeDesc(OIIO::TypeDesc::STRING, 3), values);
    ASSERT_TRUE(image.write(strings));
    EXPECT_TRUE(check_image_header(strings, &why)) << why;
    bytes = read_text(strings);
    const std::string sv_key("dfx:strings\0stringvector\0", 25);
    const size_t sv = bytes.find(sv_key);
    ASSERT_NE(sv, std::string::npos);
    ASSERT_EQ(bytes.substr(sv + sv_key.size(), 4), std::string("\x12\0\0\0", 4)); // 18
    bytes.replace(sv + sv_key.size() + 4, 4, std::string("\xff\xff\xff\x7f", 4));
    write_text(strings, bytes);
    EXPECT_FALSE(check_image_header(strings, &why));
    EXPECT_NE(why.find("the OpenEXR attribute 'dfx:strings' (stringvector) declares 18 bytes "
                       "but its value takes more (corrupt)"),
        std::string::npos)
        << why;
}

// OIIO 2.4's DPX reader allocates the user data the header declares as it opens
// (and copies it into the metadata): the image fuzzer's find, 1.9 GB live from a 2 KB
// file. Oracle: a DPX written by OIIO reads; its user-data size (bytes 32-35, in the
// magic's byte order) patched to 400 MB is refused before the reader opens it.
TEST(InputFiles, ADpxDeclaringMoreUserDataThanItHoldsIsRefused)
{
    TempDir dir;
    const std::string good = (dir.path / "good.dpx").string();
    OIIO::ImageBuf image(OIIO::ImageSpec(8, 4, 3, OIIO::TypeUInt16));
    ASSERT_TRUE(image.write(good));
    std::string why;
    EXPECT_TRUE(check_image_header(good, &why)) << why;
    std::string bytes = read_text(good);
    ASSERT_GE(bytes.size(), size_t(2048));
    const bool big = bytes.compare(0, 4, "SDPX") == 0;
    ASSERT_TRUE(big || bytes.compare(0, 4, "XPDS") == 0);
    const std::string huge = big ? std::string("\x18\0\0\0", 4) : std::string("\0\0\0\x18", 4);
    bytes.replace(32, 4, huge); // 0x18000000 = 402653184
    const std::string bomb = (dir.path / "bomb.dpx").string();
    write_text(bomb, bytes);
    EXPECT_FALSE(check_image_header(bomb, &why));
    EXPECT_NE(why.find("cannot read '" + bomb
                  + "': the DPX header declares 402653184 bytes of user data but the file has "),
        std::string::npos)
        << why;

    // No pixels: 0 pixels per line (bytes 772-775) and 2015101505 lines (776-779).
    // Nothing by the budget, yet the reader sizes from the lines (the fuzzer's find,
    // a 16 GB buffer): refused in the header check.
    bytes = read_text(good);
    auto u32 = [big](std::uint32_t v) {
        std::string b(4, '\0');
        for (int i = 0; i < 4; ++i)
            b[big ? 3 - i : i] = char((v >> (8 * i)) & 0xff);
        return b;
    };
    bytes.replace(772, 4, u32(0));
    bytes.replace(776, 4, u32(2015101505u));
    const std::string empty = (dir.path / "empty.dpx").string();
    write_text(empty, bytes);
    EXPECT_FALSE(check_image_header(empty, &why));
    EXPECT_NE(
        why.find("'" + empty + "' has no pixels (0x2015101505, 3 channels)"), std::string::npos)
        << why;
}

TEST(InputFiles, OnlyRegularFilesAreRead)
{
    TempDir dir;
    const std::string fifo = (dir.path / "pipe.exr").string();
    ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
    std::string why;
    EXPECT_FALSE(check_input_file(fifo, &why));
    EXPECT_EQ(why, "cannot read '" + fifo + "': not a regular file (a FIFO)");
    EXPECT_FALSE(check_input_file(dir.path.string(), &why));
    EXPECT_EQ(why, "cannot read '" + dir.path.string() + "': it is a folder");
    EXPECT_FALSE(check_input_file((dir.path / "none").string(), &why));
    EXPECT_NE(why.find("file does not exist"), std::string::npos);
    EXPECT_FALSE(check_input_file("/dev/null", &why));
    EXPECT_NE(why.find("a character device"), std::string::npos) << why;
}

TEST(NonFinite, CountsAndFirstPositionInScanOrder)
{
    OIIO::ImageBuf image(OIIO::ImageSpec(8, 4, 2, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(image);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    float px[2] = { 0.0f, nan };
    image.setpixel(5, 1, px);
    px[0] = inf;
    px[1] = nan;
    image.setpixel(2, 3, px);
    for (int threads : { 1, 3 }) {
        const NonFiniteCount found = find_non_finite(image, {}, threads);
        EXPECT_EQ(found.nan, 2u);
        EXPECT_EQ(found.inf, 1u);
        EXPECT_EQ(found.x, 5);
        EXPECT_EQ(found.y, 1);
        EXPECT_EQ(found.channel, 1);
        EXPECT_EQ(describe_non_finite(found, image),
            "2 NaN and 1 infinite values (first at pixel (5, 1), channel 'G')");
    }
    MeshList meshes(1);
    meshes[0].name = "hanging_0";
    meshes[0].positions = { { 0, 0, 0 }, { inf, 0, 0 } };
    const NonFiniteCount m = find_non_finite(meshes);
    EXPECT_EQ(m.inf, 1u);
    EXPECT_EQ(describe_non_finite(m, meshes),
        "1 infinite value in vertex positions (first in mesh 0 'hanging_0', vertex 1)");
}

TEST(Frames, HugeRangesOverflowAndWrapAreErrors)
{
    std::vector<int> f;
    std::string why;
    ASSERT_TRUE(tool::parse_frame_range("2147483647", f, &why)) << why;
    EXPECT_EQ(f, (std::vector<int> { 2147483647 }));
    ASSERT_TRUE(tool::parse_frame_range("1-3x2147483647", f, &why)) << why;
    EXPECT_EQ(f, (std::vector<int> { 1 }));
    ASSERT_TRUE(tool::parse_frame_range("2147483646-2147483647", f, &why)) << why;
    EXPECT_EQ(f, (std::vector<int> { 2147483646, 2147483647 }));
    ASSERT_TRUE(tool::parse_frame_range("-2--4x2", f, &why)) << why;
    EXPECT_EQ(f, (std::vector<int> { -2, -4 }));
    EXPECT_FALSE(tool::parse_frame_range("1-1000000000", f, &why));
    EXPECT_EQ(why,
        "frame range '1-1000000000' has 1000000000 frames, more than the 1000000 dfxtool runs in "
        "one command");
    EXPECT_TRUE(f.empty());
    EXPECT_FALSE(tool::parse_frame_range("99999999999", f, &why));
    EXPECT_NE(why.find("'99999999999' is not a frame number"), std::string::npos) << why;
    for (const char* bad : { "", "1.5", "1-3x0", "1-3x-1", "1-3x1.5", "1e3", "1-", "x2" })
        EXPECT_FALSE(tool::parse_frame_range(bad, f, &why)) << bad;
}

TEST(Grammar, UnterminatedQuoteIsAnError)
{
    EXPECT_EQ(tool::parse_arg("--verb:a='x:y'").error, "");
    EXPECT_EQ(tool::parse_arg("--verb:a='x:y").error, "unterminated ' quote in '--verb:a='x:y'");
    EXPECT_EQ(tool::parse_arg("--verb:a=\"x").error, "unterminated \" quote in '--verb:a=\"x'");
}

TEST(OutputCommit, NoReplaceRenameKeepsAnExistingTarget)
{
    TempDir dir;
    const fs::path a = dir.path / "a", b = dir.path / "b";
    write_text(a, "new");
    write_text(b, "old");
    bool existed = false;
    std::string why;
    EXPECT_FALSE(rename_no_replace(a.string(), b.string(), &existed, &why));
    EXPECT_TRUE(existed);
    EXPECT_EQ(read_text(b), "old");
    fs::remove(b);
    EXPECT_TRUE(rename_no_replace(a.string(), b.string(), &existed, &why)) << why;
    EXPECT_EQ(read_text(b), "new");
    EXPECT_FALSE(fs::exists(a));
}

// The race --no-clobber must win: the target appears after the command
// checked for it and staged its temporary, before the commit.
TEST(OutputCommit, NoClobberTargetThatAppearsBeforeTheCommitIsKept)
{
    TempDir dir;
    const std::string target = (dir.path / "out.exr").string();
    std::vector<std::string> warnings;
    std::string why;
    {
        OutputCommit commit;
        const std::string tmp = commit.stage(target, /*no_clobber=*/true);
        EXPECT_EQ(fs::path(tmp).parent_path(), dir.path);
        EXPECT_EQ(fs::path(tmp).filename().string().rfind(".out.dfxtmp-", 0), 0u) << tmp;
        EXPECT_EQ(fs::path(tmp).extension(), ".exr");
        EXPECT_EQ(commit.staged_temporary(target), tmp);
        write_text(tmp, "mine");
        write_text(target, "theirs"); // the other writer wins the race
        EXPECT_TRUE(commit.commit(warnings, &why)) << why;
        EXPECT_FALSE(fs::exists(tmp));
    }
    EXPECT_EQ(read_text(target), "theirs");
    ASSERT_EQ(warnings.size(), 1u);
    EXPECT_EQ(warnings[0], target + " already exists, not overwriting.");
}

TEST(OutputCommit, AbortRemovesEveryTemporaryAndTouchesNoTarget)
{
    TempDir dir;
    const std::string one = (dir.path / "one.exr").string(), two = (dir.path / "two.obj").string();
    write_text(one, "old");
    std::string t1, t2;
    {
        OutputCommit commit;
        t1 = commit.stage(one, false);
        t2 = commit.stage(two, false);
        write_text(t1, "new");
        write_text(t2, "new");
    } // destroyed without commit
    EXPECT_FALSE(fs::exists(t1));
    EXPECT_FALSE(fs::exists(t2));
    EXPECT_EQ(read_text(one), "old");
    EXPECT_FALSE(fs::exists(two));
}

TEST(OutputCommit, StaleTemporariesOfDeadWritersAreRemoved)
{
    TempDir dir;
    const std::string own = temporary_path_for((dir.path / "mine.exr").string());
    write_text(own, "");
    write_text(dir.path / ".dead.dfxtmp-999999999-5.exr", "");
    // This process's pid with another start time: a writer that died and
    // whose pid was reused.
    const std::string name = fs::path(own).filename().string();
    const size_t dash = name.rfind('-'), dot = name.rfind('.');
    const long long start = std::stoll(name.substr(dash + 1, dot - dash - 1));
    const std::string reused
        = ".other.dfxtmp-" + std::to_string(getpid()) + "-" + std::to_string(start + 1) + ".exr";
    write_text(dir.path / reused, "");
    write_text(dir.path / ".plain.exr", "");
    EXPECT_EQ(remove_stale_temporaries(dir.path.string()), 2);
    EXPECT_TRUE(fs::exists(own)); // this process is alive
    EXPECT_TRUE(fs::exists(dir.path / ".plain.exr"));
    EXPECT_FALSE(fs::exists(dir.path / ".dead.dfxtmp-999999999-5.exr"));
    EXPECT_FALSE(fs::exists(dir.path / reused));
}
