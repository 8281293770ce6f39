//! The end-of-run summary: human-readable on stderr, or one JSON object on
//! stdout with `--json`, so scripts and benchmarks can read it.

use grid_core::MemoryBytes;
use serde::Serialize;

use crate::cli::Global;
use crate::load::Loaded;

/// Memory by component (equation 13's terms).
#[derive(Serialize, Debug, Clone, Copy)]
pub struct Memory {
    pub bit_table: usize,
    pub voxel_table: usize,
    pub references: usize,
    pub objects: usize,
    pub ids: usize,
    pub total: usize,
}

impl From<MemoryBytes> for Memory {
    fn from(m: MemoryBytes) -> Memory {
        Memory {
            bit_table: m.bit_table,
            voxel_table: m.voxel_table,
            ids: m.ids,
            references: m.references,
            objects: m.objects,
            total: m.total(),
        }
    }
}

/// What every subcommand reports about the scene and its grid.
#[derive(Serialize, Debug, Clone)]
pub struct GridSummary {
    pub scene: String,
    /// Whether the scene was a baked grid file (no model, no predictions).
    pub baked: bool,
    pub triangles: usize,
    pub primitives: usize,
    pub load_ms: f64,
    pub build_ms: f64,
    pub structure: String,
    pub resolution: [u32; 3],
    pub layout: String,
    pub occupied_voxels: usize,
    /// A nested grid's sub-voxels over all its sub-grids (0 for uniform).
    pub sub_voxels: usize,
    /// A nested grid's child grids (0 for a uniform grid).
    pub child_grids: usize,
    pub references: usize,
    pub memory_bytes: Memory,
    pub bytes_per_triangle: f64,
    pub predicted_references: Option<f64>,
    pub predicted_bytes: Option<f64>,
    pub predicted_ns_per_ray: Option<f64>,
    pub notes: Vec<String>,
}

impl GridSummary {
    pub fn of(l: &Loaded) -> GridSummary {
        let g = &l.grid;
        let memory = Memory::from(g.memory_bytes());
        // A baked grid knows its primitives, not the model's triangles.
        let triangles = l
            .mesh
            .as_ref()
            .map_or(g.primitive_count(), |m| m.triangle_count());
        GridSummary {
            scene: l.name.clone(),
            baked: l.mesh.is_none(),
            triangles,
            primitives: g.primitive_count(),
            load_ms: l.load_ms,
            build_ms: l.build_ms,
            structure: g.structure().name().to_string(),
            resolution: g.spec().resolution(),
            layout: format!("{:?}", g.layout()).to_lowercase(),
            occupied_voxels: g.occupied_voxels(),
            sub_voxels: g.sub_voxels(),
            child_grids: g.child_grids(),
            references: g.references(),
            memory_bytes: memory,
            bytes_per_triangle: memory.total as f64 / triangles.max(1) as f64,
            predicted_references: l.choice.as_ref().map(|c| c.predicted_references),
            predicted_bytes: l.choice.as_ref().map(|c| c.predicted_bytes),
            predicted_ns_per_ray: l.choice.as_ref().map(|c| c.predicted_ns_per_ray),
            notes: l.notes.clone(),
        }
    }

    /// The human-readable lines.
    pub fn lines(&self) -> Vec<String> {
        let m = &self.memory_bytes;
        let [nx, ny, nz] = self.resolution;
        let what = if self.baked {
            "a baked grid"
        } else {
            "in the grid"
        };
        let grid = if self.structure == "nested" {
            format!(
                "grid         nested: top level {nx} x {ny} x {nz} = {} voxels, {} with a sub-grid or a child grid, {} sub-voxels, {} child grids",
                u64::from(nx) * u64::from(ny) * u64::from(nz),
                self.occupied_voxels,
                self.sub_voxels,
                self.child_grids
            )
        } else {
            format!(
                "grid         {nx} x {ny} x {nz} = {} voxels ({}), {} occupied",
                u64::from(nx) * u64::from(ny) * u64::from(nz),
                self.layout,
                self.occupied_voxels
            )
        };
        let predicted = self
            .predicted_references
            .map_or(String::new(), |p| format!(" (model predicted {p:.0})"));
        vec![
            format!(
                "scene        {} ({} triangles, {} primitives {what})",
                self.scene, self.triangles, self.primitives
            ),
            format!("load         {:.1} ms", self.load_ms),
            format!("build        {:.1} ms", self.build_ms),
            grid,
            format!("references   {}{predicted}", self.references),
            format!(
                "memory       {} bytes = bit table {} + voxel table {} + references {} + objects {} + numbers {} ({:.1} bytes/triangle)",
                m.total,
                m.bit_table,
                m.voxel_table,
                m.references,
                m.objects,
                m.ids,
                self.bytes_per_triangle
            ),
        ]
    }
}

/// Prints a summary: JSON on stdout, or lines on stderr unless quiet.
pub fn emit<T: Serialize>(global: &Global, value: &T, lines: &[String]) -> anyhow::Result<()> {
    if global.json {
        println!("{}", serde_json::to_string(value)?);
    } else if !global.quiet {
        for l in lines {
            eprintln!("{l}");
        }
    }
    Ok(())
}
