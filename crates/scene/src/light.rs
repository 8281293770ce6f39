//! Point lights: those standing in for a scene's emissive surfaces, and the
//! default lighting for scenes that have none (a light placed from the
//! scene's box, and a headlight at the eye, [`HEADLIGHT_EXPOSURE`]).
//!
//! Not from the paper (which shades nothing); Whitted's 1980 model lights a
//! scene with point sources, which is what a renderer of the paper's era and
//! setting needs. Units: a light's `intensity` is radiant intensity per RGB
//! channel, so a surface at distance r facing it receives irradiance
//! `intensity / r²`. An emitter of radiance `Ke` and area A seen face on has
//! intensity `Ke · A`; that is the intensity [`lights_from_emitters`] gives
//! the point light replacing it.

use glam::{DVec3, Vec3};
use grid_core::Aabb;

use crate::mesh::Mesh;

/// Where [`default_light`] puts the light, seen from the box centre, in
/// units of the box's half-diagonal: above (+y), in front (+z, where
/// `Camera::framing` looks from) and a little to the right, so the visible
/// faces are lit and shadows fall behind and below the model.
const DEFAULT_LIGHT_DIRECTION: DVec3 = DVec3::new(0.6, 1.8, 1.4);

/// Irradiance, divided by π, that [`default_light`] delivers at the box
/// centre: a white Lambertian surface there facing the light reflects
/// radiance 1, display white, so a typical surface (grey, at an angle) lands
/// in the middle of the display range.
const DEFAULT_LIGHT_EXPOSURE: f64 = 0.6;

/// The headlight of a scene without emitters: radiance a white Lambertian
/// surface facing the eye reflects from a light at the eye whose
/// irradiance does not fall off with distance (as CAD viewers' camera
/// lights do). Together with [`default_light`] (0.6) and the renderer's
/// ambient term it keeps a white surface facing both near display white,
/// and it lights whatever the camera sees wherever the camera stands:
/// inside a closed building the light placed from the box reaches nothing,
/// the headlight everything visible.
pub const HEADLIGHT_EXPOSURE: f32 = 0.4;

/// Half-diagonal used by [`default_light`] for a box of zero size, relative
/// to the magnitude of its coordinates (or absolute at the origin), as
/// `Camera::framing` does.
const POINT_BOX_RADIUS: f64 = 1e-3;

/// An isotropic point light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLight {
    /// Where the light is.
    pub position: Vec3,
    /// Radiant intensity per RGB channel: the irradiance at distance r,
    /// facing the light, is `intensity / r²`.
    pub intensity: Vec3,
}

/// One point light for each emissive material (`Ke` not black) of `mesh`,
/// in material order: at the area-weighted centroid of the material's
/// triangles, with intensity `Ke · A` for their total area A (see the module
/// documentation). Degenerate triangles add nothing; a material whose
/// triangles have no area gives no light.
///
/// All the triangles of one material become one light, even if they form
/// several separate lamps. The light sits on (or, for a curved emitter,
/// inside) the emitter's surface: a closed emissive object therefore
/// shadows its own light, and should be given explicit lights instead.
pub fn lights_from_emitters(mesh: &Mesh) -> Vec<PointLight> {
    let materials = mesh.materials();
    let emissive: Vec<bool> = materials.iter().map(|m| m.is_emissive()).collect();
    if !emissive.contains(&true) {
        return Vec::new();
    }
    // (total area, area-weighted centroid sum) per material, in f64 so that
    // millions of small triangles add up without loss.
    let mut sums = vec![(0.0f64, DVec3::ZERO); materials.len()];
    for (t, &m) in mesh.triangle_materials().iter().enumerate() {
        let m = m as usize;
        if !emissive.get(m).copied().unwrap_or(false) {
            continue;
        }
        let [a, b, c] = mesh.triangle_positions(t).map(Vec3::as_dvec3);
        let area = 0.5 * (b - a).cross(c - a).length();
        let (total, weighted) = &mut sums[m];
        *total += area;
        *weighted += (a + b + c) * (area / 3.0);
    }
    materials
        .iter()
        .zip(sums)
        .filter(|(m, (area, _))| m.is_emissive() && *area > 0.0)
        .map(|(m, (area, weighted))| PointLight {
            position: (weighted / area).as_vec3(),
            intensity: saturate(m.emission.as_dvec3() * area),
        })
        .collect()
}

/// The point light for a scene without emitters (beside the headlight,
/// [`HEADLIGHT_EXPOSURE`]): above, in front of and a little to the right
/// of `bounds` (at about twice its size from the centre), with an intensity
/// that grows with the square of the box's size so that the image is
/// equally well exposed at any scale (see `DEFAULT_LIGHT_EXPOSURE`). White.
pub fn default_light(bounds: Aabb) -> PointLight {
    let (min, max) = (bounds.min().as_dvec3(), bounds.max().as_dvec3());
    let centre = (min + max) * 0.5;
    let mut radius = (max - min).length() * 0.5;
    if radius.is_nan() || radius <= 0.0 {
        radius = (centre.abs().max_element() * POINT_BOX_RADIUS).max(POINT_BOX_RADIUS);
    }
    let offset = DEFAULT_LIGHT_DIRECTION * radius;
    let distance_squared = offset.length_squared();
    PointLight {
        position: saturate(centre + offset),
        intensity: saturate(DVec3::splat(
            std::f64::consts::PI * DEFAULT_LIGHT_EXPOSURE * distance_squared,
        )),
    }
}

/// `v` in f32, with values beyond the f32 range held at ±`f32::MAX` rather
/// than becoming infinite.
fn saturate(v: DVec3) -> Vec3 {
    let limit = DVec3::splat(f64::from(f32::MAX));
    v.clamp(-limit, limit).as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obj::{LoadOptions, load_obj_bytes};

    /// Two emissive materials: a unit square lamp at y = 2 (two triangles,
    /// Ke 4 2 1) and a 2×1 lamp at x = 5 (Ke 1 1 1), plus a grey floor.
    const OBJ: &str = "mtllib l.mtl\n\
        v 0 2 0\nv 1 2 0\nv 1 2 1\nv 0 2 1\n\
        v 5 0 0\nv 5 2 0\nv 5 2 1\n\
        v -9 0 -9\nv 9 0 -9\nv 9 0 9\n\
        usemtl floor\nf 8 9 10\n\
        usemtl lamp\nf 1 2 3\nf 1 3 4\n\
        usemtl side\nf 5 6 7\n";
    const MTL: &str = "newmtl floor\nKd 0.5 0.5 0.5\n\
        newmtl lamp\nKe 4 2 1\n\
        newmtl side\nKe 1 1 1\n\
        newmtl unused\nKe 9 9 9\n";

    fn mesh() -> Mesh {
        let mtl = |name: &str| (name == "l.mtl").then(|| MTL.as_bytes().to_vec());
        load_obj_bytes("l.obj", OBJ.as_bytes(), &mtl, &LoadOptions::default()).unwrap()
    }

    #[test]
    fn one_light_per_emissive_material_at_its_centroid() {
        let lights = lights_from_emitters(&mesh());
        assert_eq!(lights.len(), 2, "{lights:?}");
        assert!((lights[0].position - Vec3::new(0.5, 2.0, 0.5)).length() < 1e-6);
        assert!((lights[0].intensity - Vec3::new(4.0, 2.0, 1.0)).length() < 1e-6);
        // Triangle (5,0,0) (5,2,0) (5,2,1): area 1, centroid (5, 4/3, 1/3).
        assert!((lights[1].position - Vec3::new(5.0, 4.0 / 3.0, 1.0 / 3.0)).length() < 1e-6);
        assert!((lights[1].intensity - Vec3::ONE).length() < 1e-6);
    }

    #[test]
    fn no_emitters_no_lights() {
        let square =
            Mesh::from_triangles(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
        assert!(lights_from_emitters(&square).is_empty());
    }

    #[test]
    fn default_light_is_above_in_front_and_scales_with_the_box() {
        for (scale, shift) in [(1e-6f32, 0.0f32), (1.0, 0.0), (1e6, 0.0), (1.0, 1e5)] {
            let bounds = Aabb::new(
                Vec3::new(-1.0, -0.5, -2.0) * scale + shift,
                Vec3::new(1.0, 0.5, 2.0) * scale + shift,
            )
            .unwrap();
            let light = default_light(bounds);
            let centre = (bounds.min() + bounds.max()) * 0.5;
            let to_light = (light.position - centre).as_dvec3();
            assert!(light.position.y > bounds.max().y && light.position.z > bounds.max().z);
            // Irradiance / π at the centre: the exposure constant, at every
            // scale (to the rounding of an f32 position at 1e5, 0.8%).
            let e = f64::from(light.intensity.x) / to_light.length_squared() / std::f64::consts::PI;
            assert!(
                (e - DEFAULT_LIGHT_EXPOSURE).abs() < 1e-2,
                "{scale} {shift}: {e}"
            );
            assert_eq!(light.intensity.x, light.intensity.z);
        }
        let point = Aabb::new(Vec3::ONE, Vec3::ONE).unwrap();
        assert!(default_light(point).position.y > 1.0);
        let huge = Aabb::new(Vec3::splat(-3e38), Vec3::splat(3e38)).unwrap();
        let light = default_light(huge);
        assert!(light.intensity.is_finite() && light.position.is_finite());
    }
}
