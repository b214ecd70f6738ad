// SPDX-License-Identifier: Apache-2.0
// Mesh file bytes -> the host's read path: the mesh file checks (size, PLY
// header against the body and the budget), Open Asset Import, the scene graph
// walk, welding and check_mesh. The first byte picks the extension the bytes
// are read as.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include <dfx/budget.h>
#include <dfx/mesh.h>

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    static const bool budget_set = [] {
        dfx::set_memory_budget(std::uint64_t(64) << 20, "fuzzing");
        return true;
    }();
    (void)budget_set;
    if (size < 1)
        return 0;
    static const char* exts[] = { ".obj", ".ply", ".gltf", ".glb" };
    const std::string path = "/tmp/dfx_fuzz_mesh_" + std::to_string(getpid())
        + exts[data[0] % (sizeof(exts) / sizeof(exts[0]))];
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f)
        return 0;
    std::fwrite(data + 1, 1, size - 1, f);
    std::fclose(f);
    dfx::MeshList meshes;
    std::string why;
    (void)dfx::read_meshes(path, meshes, &why, dfx::MeshFrame::YUp);
    std::remove(path.c_str());
    return 0;
}
