//! The stages of the pipeline and which of them exist in this build.

use std::fmt;

/// A pipeline stage, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Read, validate, find features (paper Sections 4-5).
    Geometry,
    /// Directionality and size field (Section 5).
    Field,
    /// Cell packing (Section 6).
    Packing,
    /// Tetrahedral mesh of the packed nodes (Section 7).
    TetMesh,
    /// Tet-to-hex/prism merge (Section 8).
    HexDominant,
    /// Quality report and mesh writers (Section 9).
    Output,
}

impl Stage {
    /// All stages in pipeline order.
    pub const ALL: [Stage; 6] = [Stage::Geometry, Stage::Field, Stage::Packing, Stage::TetMesh, Stage::HexDominant, Stage::Output];

    /// True when this build implements the stage.
    pub fn implemented(self) -> bool {
        true
    }

    /// The first stage this build lacks, if any.
    pub fn first_missing() -> Option<Stage> {
        Self::ALL.into_iter().find(|s| !s.implemented())
    }
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Stage::Geometry => "geometry (surface input and features, Sec. 4-5)",
            Stage::Field => "field (directionality and size, Sec. 5)",
            Stage::Packing => "packing (rectangular solid cells, Sec. 6)",
            Stage::TetMesh => "tetrahedral mesh (advancing front, Sec. 7)",
            Stage::HexDominant => "hex-dominant conversion (Sec. 8)",
            Stage::Output => "quality report and mesh writers (Sec. 9)",
        })
    }
}
