// SPDX-License-Identifier: Apache-2.0
// PhotoEnv (`--photoenv`): a lat-long panorama of the photo's own surroundings
// (README.md beside this file).
//
// Each texel's direction d (the scene's world, as every panorama; DropletFX's
// camera-centred world turned by the proxy's pose) is projected into the
// photo as a point at unit distance from the camera, so the photo's
// background is taken as far away — the rule DropletRender's backplate uses
// (dfx/backplate.h, the same lookup). Inside the frame a texel is the photo
// averaged over the texel's cone (2 × 2 sub-texel directions), with a weight
// that falls to 0 over the backplate's border; outside, the push-pull fill of
// OpenImageIO (ImageBufAlgo::fillholes_pushpull) continues the frame's
// colours smoothly over the rest of the sphere. The fill runs on two turns of
// the panorama side by side, read back from the middle turn, so it wraps
// around continuously (push-pull does not wrap); the seam of the lat-long
// convention (dfx/latlong.h) is −Z, where the camera looks.
//
// Its pixels are the photo's radiance, in the units of the stroke solve's
// lights, so it can be used as DropletRender's environment as it is or after
// --shrescale. What it cannot know: the light behind the camera and above the
// frame is an extrapolation of the frame's edges, and the sun is not in it
// (a clipped JPEG has no sun; DropletRender adds E_sun).
#pragma once

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

struct PhotoEnvSettings {
    int width = 1024; ///< panorama width in texels (height = width / 2)
};
const ParamTable<PhotoEnvSettings>& photo_env_params();

struct PhotoEnvResult : Result {
    OIIO::ImageBuf panorama; ///< RGB, width × width/2, lat-long (dfx/latlong.h)
    /// Fraction of the sphere's solid angle the photo covers (weight-weighted).
    double frame_fraction = 0;
};

/// The panorama of `photo` (≥ 3 channels, scene-linear) seen by the camera of
/// `proxy` (dfx:hfov, dfx:pitch, dfx:roll, optional dfx:world_from_camera;
/// made on this photo: the same windows).
bool photo_env(PhotoEnvResult& out, const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const PhotoEnvSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
PhotoEnvResult photo_env(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const PhotoEnvSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class PhotoEnvOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
