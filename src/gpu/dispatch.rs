//! Dispatch shapes of the 1-D kernels: threads in workgroups of
//! [`WORKGROUP_SIZE`], workgroups in a 2-D grid of rows of at most
//! [`MAX_GROUPS`] (a dispatch dimension's limit), which the shaders number
//! `wid.x + wid.y * nwg.x` and skip past the last (`flat_index` in
//! wgsl/shared/cells.wgsl).

/// Workgroup size of the 1-D kernels (must match `@workgroup_size` in wgsl/).
pub const WORKGROUP_SIZE: u32 = 64;

/// Most workgroups per dispatch dimension.
pub const MAX_GROUPS: u32 = 65535;

/// The 2-D workgroup grid for `n` threads.
pub fn groups(n: u32) -> (u32, u32) {
    workgroup_grid(n.div_ceil(WORKGROUP_SIZE), MAX_GROUPS)
}

/// `g` workgroups (at least one) as a 2-D grid of rows of at most `row`.
pub fn workgroup_grid(g: u32, row: u32) -> (u32, u32) {
    let g = g.max(1);
    if g <= row {
        (g, 1)
    } else {
        (row, g.div_ceil(row))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_cover_the_threads_in_rows() {
        assert_eq!(groups(0), (1, 1));
        assert_eq!(groups(64), (1, 1));
        assert_eq!(groups(65), (2, 1));
        let (x, y) = groups(64 * MAX_GROUPS + 1);
        assert_eq!((x, y), (MAX_GROUPS, 2));
        assert_eq!(workgroup_grid(10, 3), (3, 4));
    }
}
