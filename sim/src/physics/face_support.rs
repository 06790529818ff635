//! Contact support for the wide faces of convex hulls.
//!
//! parry3d 0.31 builds a face–face contact from at most the first four vertices of each face
//! (`ConvexPolyhedron::local_support_feature`, "TODO: select four vertices that maximize the
//! area"). A can's round cap has 36: it then stands on a 30° arc of its rim, and a tall can
//! wobbles, walks across the table or falls over. For every face with more than four vertices
//! the physics adds a massless pyramid from the hull's centre onto four of the face's vertices
//! spanning the largest area, so that contacts on that face cover it.

use rapier3d::parry::shape::ConvexPolyhedron;
use rapier3d::prelude::Vector;

/// Four vertices of the convex polygon `face` (vertices in order around it) a quarter of the
/// polygon apart, spanning the largest area among such choices (the inscribed square of a
/// round cap).
pub fn widest_quad(face: &[Vector]) -> [Vector; 4] {
    let n = face.len();
    let quad = |s: usize| [0, 1, 2, 3].map(|k| face[(s + k * n / 4) % n]);
    let area = |q: &[Vector; 4]| (q[2] - q[0]).cross(q[3] - q[1]).length();
    (0..n.div_ceil(4).max(1))
        .map(quad)
        .max_by(|a, b| area(a).total_cmp(&area(b)))
        .expect("a face has vertices")
}

/// The support pyramids of `hull` (see the module documentation): for each face with more
/// than four vertices, the hull's vertex centroid and the face's widest quad.
pub fn support_pyramids(hull: &ConvexPolyhedron) -> Vec<[Vector; 5]> {
    let points = hull.points();
    let centre = points.iter().fold(Vector::ZERO, |a, p| a + *p) / points.len() as f32;
    let adjacent = hull.vertices_adj_to_face();
    hull.faces()
        .iter()
        .filter(|f| f.num_vertices_or_edges > 4)
        .map(|f| {
            let first = f.first_vertex_or_edge as usize;
            let face: Vec<Vector> = adjacent[first..first + f.num_vertices_or_edges as usize]
                .iter()
                .map(|&v| points[v as usize])
                .collect();
            let [a, b, c, d] = widest_quad(&face);
            [a, b, c, d, centre]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prism(sides: usize, radius: f32, half_height: f32) -> ConvexPolyhedron {
        let mut pts = Vec::new();
        for k in 0..sides {
            let a = k as f32 * std::f32::consts::TAU / sides as f32;
            for z in [-half_height, half_height] {
                pts.push(Vector::new(radius * a.cos(), radius * a.sin(), z));
            }
        }
        ConvexPolyhedron::from_convex_hull(&pts).expect("a prism")
    }

    #[test]
    fn a_36_sided_prism_gets_the_inscribed_square_of_each_cap() {
        let hull = prism(36, 0.04, 0.1);
        let pyramids = support_pyramids(&hull);
        assert_eq!(
            pyramids.len(),
            2,
            "the two caps; the sides have four vertices"
        );
        for p in &pyramids {
            let side = (p[1] - p[0]).length();
            assert!((side - 0.04 * 2f32.sqrt()).abs() < 1e-5, "side {side}");
            assert!(p[4].length() < 1e-6, "apex at the centre");
        }
        assert!(support_pyramids(&prism(4, 0.04, 0.1)).is_empty());
    }
}
