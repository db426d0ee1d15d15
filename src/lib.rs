//! hexpack: fully automatic hex-dominant meshing by packing rectangular solid
//! cells (Yamakawa and Shimada, IJNME 2003).
//!
//! The pipeline is one stage per module, data flowing one way:
//! [`geometry`] (read and validate the surface, find features) ->
//! [`field`] (directionality and size M(x) = R(x) S(x)) -> packing ->
//! tetmesh -> hexdom -> quality / io; [`mesher`] runs them in order.

pub mod fasthash;
pub mod field;
pub mod geometry;
pub mod gpu;
pub mod hexdom;
pub mod io;
pub mod mesher;
pub mod packing;
pub mod quality;
pub mod tetmesh;
