//! Materials: what an MTL `newmtl` block defines, or the default for
//! faces without one. The `mtl` module reads them.
//!
//! Not from the paper (which shades nothing); the fields follow the MTL
//! specification (Wavefront Technologies, "Advanced Visualizer" manual,
//! appendix B1). Invariants: every number of a loaded material is finite and
//! the dissolve is in [0, 1].

use glam::Vec3;

/// `Kd` when the MTL file gives none, or no MTL file defines the material: a
/// light grey, as most viewers show an unmaterialed mesh, so that geometry
/// with a missing material stays visible rather than black.
pub const DEFAULT_DIFFUSE: f32 = 0.8;

/// `Ns` when not given: the Phong exponent tinyobjloader and tobj's users
/// assume; it only matters once `Ks` is non-zero.
pub const DEFAULT_SHININESS: f32 = 1.0;

/// A surface material, from an MTL `newmtl` block or a default.
///
/// Colours are linear RGB factors as written in the file. The defaults (see
/// [`Material::default`]) are those of a plain matte grey surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// The `newmtl` name; `""` for the default material of faces before any
    /// `usemtl`.
    pub name: String,
    /// `Ka`: ambient colour (default black).
    pub ambient: Vec3,
    /// `Kd`: diffuse colour (default [`DEFAULT_DIFFUSE`] grey).
    pub diffuse: Vec3,
    /// `Ks`: specular colour (default black: no highlight).
    pub specular: Vec3,
    /// `Ns`: specular (Phong) exponent (default [`DEFAULT_SHININESS`]).
    pub shininess: f32,
    /// `Ke`: emitted radiance (default black: not a light).
    pub emission: Vec3,
    /// `Ni`: index of refraction (default 1: no bending).
    pub ior: f32,
    /// `d`, or `1 - Tr`: opacity in [0, 1] (default 1: opaque). Where a file
    /// gives both, `d` wins (as in tinyobjloader), with a warning if they
    /// disagree.
    pub dissolve: f32,
    /// `Tf`: transmission filter, the colour let through a transparent
    /// surface (default white).
    pub transmission_filter: Vec3,
    /// `illum`: the MTL illumination model 0 to 10, if given.
    pub illum: Option<u8>,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: String::new(),
            ambient: Vec3::ZERO,
            diffuse: Vec3::splat(DEFAULT_DIFFUSE),
            specular: Vec3::ZERO,
            shininess: DEFAULT_SHININESS,
            emission: Vec3::ZERO,
            ior: 1.0,
            dissolve: 1.0,
            transmission_filter: Vec3::ONE,
            illum: None,
        }
    }
}

impl Material {
    /// A default-valued material called `name`.
    pub fn named(name: impl Into<String>) -> Self {
        Material {
            name: name.into(),
            ..Material::default()
        }
    }

    /// `Tr`, the transparency: `1 - dissolve`.
    pub fn transparency(&self) -> f32 {
        1.0 - self.dissolve
    }

    /// Whether the material emits light (`Ke` not black).
    pub fn is_emissive(&self) -> bool {
        self.emission.cmpgt(Vec3::ZERO).any()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_an_opaque_matte_grey() {
        let m = Material::named("grey");
        assert_eq!(m.name, "grey");
        assert_eq!(m.diffuse, Vec3::splat(DEFAULT_DIFFUSE));
        assert_eq!(m.transparency(), 0.0);
        assert!(!m.is_emissive());
        let lamp = Material {
            emission: Vec3::new(0.0, 0.0, 2.0),
            dissolve: 0.25,
            ..Material::default()
        };
        assert!(lamp.is_emissive());
        assert_eq!(lamp.transparency(), 0.75);
    }
}
