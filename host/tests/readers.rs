//! Readers on hand-made files: every malformed input names its file, line and field.

use std::path::Path;

use sgreg_host::io::{PairSet, ReadError, detect_layout, read_scene, read_transform};
use sgreg_host::labels::LabelVocabulary;

const HEADER: &str =
    "node_id,label,score,center_x,center_y,center_z,extent_x,extent_y,extent_z,yaw\n";

/// A binary little-endian PLY with x, y, z, instance (and rgb).
fn write_ply(path: &Path, points: &[([f32; 3], i32)]) {
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nproperty int instance\nproperty uchar red\nproperty uchar green\n\
         property uchar blue\nend_header\n",
        points.len()
    )
    .into_bytes();
    for (p, instance) in points {
        for c in p {
            bytes.extend(c.to_le_bytes());
        }
        bytes.extend(instance.to_le_bytes());
        bytes.extend([10, 20, 30]);
    }
    std::fs::write(path, bytes).unwrap();
}

fn scene_dir(nodes: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("nodes.csv"), format!("{HEADER}{nodes}")).unwrap();
    let points: Vec<_> =
        (0..10).map(|i| ([i as f32 * 0.1, 0.0, 0.0], if i < 6 { 3 } else { 9 })).collect();
    write_ply(&dir.path().join("points.ply"), &points);
    dir
}

#[test]
fn reads_an_interchange_scene() {
    let dir = scene_dir("3,Office_Chair,0.8,1,2,3,0.5,0.4,0.9,0.1\n9,wall,1.0,0,0,1,4,0.1,2.5,\n");
    assert_eq!(detect_layout(dir.path()), Some(sgreg_host::io::SceneLayout::Interchange));
    let scene = read_scene(dir.path()).unwrap();
    assert_eq!(scene.nodes.len(), 2);
    assert_eq!(scene.nodes[0].label, "office chair");
    assert_eq!(scene.nodes[0].yaw, Some(0.1));
    assert_eq!(scene.nodes[1].yaw, None);
    assert_eq!(scene.points.len(), 10);
    assert_eq!(scene.point_counts(), vec![6, 4]);
    let mut vocabulary = LabelVocabulary::new();
    let (graph, kept) = scene.to_graph::<4>(&mut vocabulary).unwrap();
    assert_eq!(graph.len(), 2);
    assert_eq!(kept, vec![0, 1]);
    assert!(graph.nodes()[0].covariance.is_some());
    // Over capacity: the node with the most points is kept.
    let (graph, kept) = scene.to_graph::<1>(&mut vocabulary).unwrap();
    assert_eq!((graph.nodes()[0].id, kept), (3, vec![0]));
}

fn field_error(nodes: &str) -> (u64, String, String) {
    let dir = scene_dir(nodes);
    match read_scene(dir.path()) {
        Err(ReadError::Field { path, line, field, message }) => {
            assert!(path.ends_with("nodes.csv"));
            (line, field, message)
        }
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn malformed_nodes_name_line_and_field() {
    let good = "3,chair,1,1,2,3,0.5,0.4,0.9,0\n";
    let (line, field, _) = field_error(&format!("{good}4,chair,1,1,x,3,0.5,0.4,0.9,0\n"));
    assert_eq!((line, field.as_str()), (3, "center_y"));
    let (_, field, message) = field_error(&format!("{good}4,chair,1,1,2,3,-0.5,0.4,0.9,0\n"));
    assert_eq!((field.as_str(), message.as_str()), ("extent_x", "extent is negative"));
    let (_, field, _) = field_error(&format!("{good}70000,chair,1,1,2,3,0.5,0.4,0.9,0\n"));
    assert_eq!(field, "node_id");
    let (_, field, message) = field_error(&format!("{good}{good}"));
    assert_eq!(field, "node_id");
    assert!(message.contains("twice"));
    let (_, field, message) = field_error(&format!("{good}4,chair,1,1,2,inf,0.5,0.4,0.9,0\n"));
    assert_eq!((field.as_str(), message.contains("not finite")), ("center_z", true));
    let (_, field, _) = field_error("5,,1,1,2,3,0.5,0.4,0.9,0\n");
    assert_eq!(field, "label");
}

#[test]
fn bad_files_are_errors_not_panics() {
    let dir = scene_dir("3,chair,1,1,2,3,0.5,0.4,0.9,0\n");
    std::fs::write(dir.path().join("points.ply"), b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\nend_header\n\x00").unwrap();
    let e = read_scene(dir.path()).unwrap_err().to_string();
    assert!(e.contains("points.ply"), "{e}");
    std::fs::write(dir.path().join("points.ply"), b"not a ply").unwrap();
    assert!(matches!(read_scene(dir.path()), Err(ReadError::Format { .. })));
    std::fs::write(dir.path().join("nodes.csv"), "id,label\n1,chair\n").unwrap();
    let e = read_scene(dir.path()).unwrap_err().to_string();
    assert!(e.contains("nodes.csv") && e.contains("node_id"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    assert!(matches!(read_scene(empty.path()), Err(ReadError::UnknownLayout { .. })));
}

#[test]
fn transforms_must_be_rigid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.txt");
    std::fs::write(&path, "0 -1 0 1\n1 0 0 2\n0 0 1 3\n0 0 0 1\n").unwrap();
    let t = read_transform(&path).unwrap();
    assert!((t.translation.vector.x - 1.0).abs() < 1e-12);
    std::fs::write(&path, "2 0 0 1\n0 1 0 2\n0 0 1 3\n0 0 0 1\n").unwrap();
    assert!(matches!(read_transform(&path), Err(ReadError::Format { .. })));
    std::fs::write(&path, "1 0 0 1\n0 1 0 2\n0 0 1 x\n0 0 0 1\n").unwrap();
    match read_transform(&path) {
        Err(ReadError::Field { line, field, .. }) => assert_eq!((line, field.as_str()), (3, "m23")),
        other => panic!("{other:?}"),
    }
    std::fs::write(&path, "1 0 0 1\n0 1 0 2\n").unwrap();
    assert!(matches!(read_transform(&path), Err(ReadError::Format { .. })));
}

#[test]
fn reads_an_fmfusion_scene() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("instance_info.txt"),
        "# instance_id;semantic_class(aggregate_score);observation_count;label_measurements;points_number\n\
         0012;floor(0.90);12;floor(0.90),;3;\n0019;Trash_Can(0.50);4;x;2;\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("instance_box.txt"),
        "# header\n0012;1,2,0;1,0,0,0,1,0,0,0,1;5,4,0.1;\n0019;3,1,0.5;0,-1,0,1,0,0,0,0,1;0.3,0.6,0.5;\n",
    )
    .unwrap();
    write_ply(&dir.path().join("0012.ply"), &[([0.0; 3], 0), ([1.0; 3], 0), ([2.0; 3], 0)]);
    write_ply(&dir.path().join("0019.ply"), &[([3.0; 3], 0), ([3.1; 3], 0)]);
    let scene = read_scene(dir.path()).unwrap();
    assert_eq!(scene.nodes.len(), 2);
    assert_eq!(scene.nodes[1].label, "trash can");
    assert_eq!(scene.nodes[1].score, 0.5);
    // Width > length: swapped, and the yaw (90° from R) turns by another 90°.
    assert_eq!(scene.nodes[1].extent.x, 0.6);
    assert!((scene.nodes[1].yaw.unwrap() - std::f32::consts::PI).abs() < 1e-6);
    assert_eq!(scene.point_counts(), vec![3, 2]);
    std::fs::remove_file(dir.path().join("0019.ply")).unwrap();
    let e = read_scene(dir.path()).unwrap_err().to_string();
    assert!(e.contains("0019.ply"), "{e}");
}

#[test]
fn pair_sets_report_bad_lines() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("pairs.txt"), "a b\nc\n").unwrap();
    std::fs::create_dir(dir.path().join("gt")).unwrap();
    std::fs::write(dir.path().join("gt/a-b.txt"), "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n").unwrap();
    match PairSet::open(dir.path()) {
        Err(ReadError::Field { line, .. }) => assert_eq!(line, 2),
        other => panic!("{other:?}"),
    }
    std::fs::write(dir.path().join("pairs.txt"), "a b\n").unwrap();
    let set = PairSet::open(dir.path()).unwrap();
    assert_eq!(set.pairs[0].kind, "unknown");
    assert!(set.pairs[0].src_dir.ends_with("scenes/a"));
}
