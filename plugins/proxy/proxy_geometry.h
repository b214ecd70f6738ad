// SPDX-License-Identifier: Apache-2.0
// ProxyGeometry (paper §4.1): the coarse geometry of the photographed object as
// one analytic shape — plane, cylinder, spindle or sphere — placed by
// pixel-space parameters, seen by the pinhole camera of camera.h.
//
// Output (one data image, the PROXY layout of dfx/layouts.h, docs/design.md §9):
//   7 float channels N.X N.Y N.Z P.X P.Y P.Z A
//   N = unit world normal at the hit, P = world position (metres), A = coverage
//   in [0, 1] (antialiased at the silhouette); N = P = 0 where A = 0.
//   Metadata dfx:hfov, dfx:pitch, dfx:roll (degrees) and dfx:proxy (the shape).
//
// Placement: a pixel position (px, py) "at depth d" is the point of its ray
// whose camera-space depth (distance along the view axis) is d metres; a length
// of R pixels at depth d is R·d/f metres (f = focal length in pixels), i.e. the
// pixel footprint. The camera is outside every shape (checked).
#pragma once

#include <array>
#include <optional>
#include <string>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>
#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

/// One analytic proxy shape in world space (metres).
struct ProxyShape {
    enum class Kind { Plane, Cylinder, Spindle, Sphere };
    Kind kind = Kind::Plane;
    Imath::V3d point; ///< plane: a point on it; sphere: centre; cylinder/spindle: axis start
    Imath::V3d axis_end; ///< cylinder/spindle: axis end
    Imath::V3d normal; ///< plane: unit normal, facing the camera
    double radius = 0; ///< sphere/cylinder radius; spindle: the largest radius R
    double exponent = 1; ///< spindle profile r(u) = R·sin(πu)^exponent, u ∈ [0,1]

    /// A one-line description for dfx:proxy and messages.
    std::string describe() const;
};
/// "plane", "cylinder", "spindle", "sphere": the shape's name on the command line.
const char* proxy_shape_name(ProxyShape::Kind kind);

/// The parameters of ProxyGeometry (proxy_params() binds them). Placement is
/// in pixels at camera-space depth `depth`; angles in degrees.
struct ProxySettings {
    ProxyShape::Kind shape = ProxyShape::Kind::Plane;
    double depth = 0.3; ///< metres, of the placement points (a close-up)
    /// Cylinder/spindle: camera-space depth of the p1 end (unset: `depth`, an axis
    /// parallel to the image plane); p0 stays at `depth`, the radius is pixels there.
    std::optional<double> depth1;
    /// Unset: the photo's dfx:hfov, else EXIF, else a 50 mm lens; 0: EXIF, else 50 mm.
    std::optional<double> hfov;
    std::optional<double> pitch, roll; ///< unset: the photo's dfx:pitch/roll, else 0
    /// A camera placed in a scene (dfx/camera.h CameraPose): a JSON camera
    /// file in Blender's conventions, or a row-major 4x4 world_from_camera of
    /// a Y-up world. Either sets pitch and roll (and the file the hfov).
    std::string camera;
    std::optional<std::array<double, 16>> world_from_camera;
    std::optional<Imath::V2d> p0, p1; ///< cylinder/spindle axis ends, pixels (required)
    std::optional<Imath::V2d> center; ///< sphere centre / plane point; unset: image centre
    double radius = 0; ///< pixels at depth
    double tilt = 0, yaw = 0; ///< plane normal turned towards camera +Y / +X
    double exponent = 1; ///< spindle profile R·sin(πu)^exponent
    int samples = 8; ///< silhouette sub-grid per axis
    ProgressFn progress; ///< not a parameter
};
const ParamTable<ProxySettings>& proxy_params();

/// A ray hit: t along the unit direction from the camera centre (the origin).
struct ProxyHit {
    double t = 0;
    Imath::V3d position, normal;
};

/// First intersection of the ray origin + t·dir (t > 0, |dir| = 1) with the
/// shape's camera-facing surface. Cylinder: the lateral surface between the
/// two axis ends (open ends; a ray that would only meet the inside misses).
bool intersect_proxy(const ProxyShape& shape, const Imath::V3d& dir, ProxyHit& hit);

/// A continuous signed "silhouette function" of the ray direction: negative
/// exactly when intersect_proxy() hits, positive when it misses, zero on the
/// silhouette. Coverage is the area where it is negative, integrated over the
/// pixel by linear interpolation on a sub-grid.
double proxy_silhouette_function(const ProxyShape& shape, const Imath::V3d& dir);

/// The analytic surface normal at a point of the surface (for tests and the
/// renderer): sphere (p − c)/R, cylinder radial, spindle from the implicit
/// function ρ − r(u), plane the plane normal.
Imath::V3d proxy_normal_at(const ProxyShape& shape, const Imath::V3d& p);

/// The point of pixel position (px, py) at camera-space depth `depth`.
Imath::V3d point_at_depth(const Camera& cam, double px, double py, double depth);

/// Exact area of {g < 0} in the unit square when g is interpolated linearly
/// along the square's edges from corner values (g00 top-left, g10 top-right,
/// g11 bottom-right, g01 bottom-left), i.e. the polygon clipped by g = 0.
double clipped_square_area(double g00, double g10, double g11, double g01);

/// Build the shape from the settings (pixel-space placement). Returns false
/// with a message naming the parameter when it is invalid.
bool proxy_shape_from_settings(
    const Camera& cam, const ProxySettings& settings, ProxyShape& shape, std::string* error);

/// The camera of a photo: an explicit setting > the photo's dfx:hfov/pitch/roll
/// > EXIF FocalLengthIn35mmFilm > a 50 mm lens (camera.h); the pitch and roll
/// used (degrees) and where the field of view came from.
Camera proxy_camera(const OIIO::ImageSpec& photo, const ProxySettings& settings,
    double* pitch_degrees = nullptr, double* roll_degrees = nullptr, FovSource* source = nullptr);

/// The building block: render the PROXY image of `shape` seen by `cam` into
/// dst (allocated as cam.width × cam.height × 7 float when uninitialised).
/// `samples`: n, the per-axis sub-grid of silhouette pixels (coverage error
/// O(1/n²) for smooth silhouettes). Pixels whose 4 corners and centre agree are
/// taken as fully in or out. Errors on dst.
bool render_proxy(OIIO::ImageBuf& dst, const Camera& cam, const ProxyShape& shape, int samples = 8,
    OIIO::ROI roi = {}, int nthreads = 0, const ProgressFn& progress = {});

struct ProxyResult : Result {
    OIIO::ImageBuf proxy; ///< PROXY layout, with camera and dfx:proxy metadata
    ProxyShape shape;
    Camera camera;
};

/// Working form: the PROXY image of the shape the settings place in `photo`
/// (its size, EXIF and dfx: metadata only), over `roi` (default: all).
bool proxy_geometry(ProxyResult& out, const OIIO::ImageBuf& photo,
    const ProxySettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
ProxyResult proxy_geometry(const OIIO::ImageBuf& photo, const ProxySettings& settings = {},
    OIIO::ROI roi = {}, int nthreads = 0);

/// The registry entry.
class ProxyGeometryOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
