//! Registration against a remote agent's coarse message, and the scene-graph blob a companion
//! board receives from its mapping module.

use proptest::prelude::*;
use sgreg_core::coarse::{CoarseConfig, CoarseWorkspace, RemoteWorkspace};
use sgreg_core::graph::{ClassNames, GraphError, LabelClasses, SceneGraph};
use sgreg_core::message::profile::ESP_NOW_V1;
use sgreg_core::message::{
    CoarseSender, GraphBlobError, RemoteMap, ReplayGuard, SenderConfig, graph_blob_max_len,
    read_graph_blob, weights_tag, write_graph_blob,
};
use sgreg_core::sample::{office_reference, office_source, relabel};

// `RemoteWorkspace` needs N >= 62 (its score matrix lends the encoder its triplet buffer).
const N: usize = 64;

fn office() -> (SceneGraph<N>, SceneGraph<N>, sgreg_weights::Model<'static>) {
    let model = sgreg_weights::shipped().unwrap();
    let src = relabel(&office_source::<N>().unwrap(), &model.names).unwrap();
    let reference = relabel(&office_reference::<N>().unwrap(), &model.names).unwrap();
    (src, reference, model)
}

#[test]
fn a_graph_blob_round_trips_and_bad_blobs_are_typed_errors() {
    let (src, _, _) = office();
    let mut buf = [0u8; graph_blob_max_len(N)];
    let blob = write_graph_blob(&src, &mut buf).unwrap().to_vec();
    assert_eq!(read_graph_blob::<N>(&blob).unwrap(), src);
    for cut in 0..blob.len() {
        assert!(read_graph_blob::<N>(&blob[..cut]).is_err(), "prefix of {cut} bytes accepted");
    }
    let mut other = blob.clone();
    other[0] = 9;
    assert_eq!(read_graph_blob::<N>(&other), Err(GraphBlobError::Version(9)));
    let mut longer = blob.clone();
    longer.push(0);
    assert_eq!(read_graph_blob::<N>(&longer), Err(GraphBlobError::TrailingBytes));
    assert_eq!(
        read_graph_blob::<4>(&blob),
        Err(GraphBlobError::Graph(GraphError::CapacityExceeded { capacity: 4 }))
    );
    let mut small = [0u8; 40];
    assert_eq!(write_graph_blob(&src, &mut small), Err(GraphBlobError::BufferTooSmall));
}

proptest! {
    #[test]
    fn random_blobs_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read_graph_blob::<N>(&bytes);
        let mut flipped = bytes.clone();
        if let Some(b) = flipped.get_mut(0) {
            *b = 1;
        }
        let _ = read_graph_blob::<N>(&flipped);
    }
}

#[test]
fn registering_against_the_received_message_agrees_with_encoding_both_graphs() {
    let (src, reference, model) = office();
    let classes = LabelClasses::from_labels(model.names.iter(), &ClassNames::DEFAULT);
    let config = CoarseConfig::default();
    let mut local = Box::new(CoarseWorkspace::<N, { 3 * N }>::new());
    let both = local.register_learned(&src, &reference, &classes, &model, &config).unwrap();

    // The reference agent encodes its own graph and broadcasts it.
    let mut remote_side = Box::new(CoarseWorkspace::<N, { 3 * N }>::new());
    remote_side.prepare(&reference, &reference, &classes).unwrap();
    remote_side.encode(&model).unwrap();
    let features = remote_side.features()[0];
    // What the reference agent sends: its graph as encoded (ceiling labels dropped).
    let sent = &remote_side.graphs()[0];
    let mut sender = CoarseSender::<N>::new(SenderConfig::new(2, weights_tag(&model)));
    let mut frames = Vec::new();
    let mut buf = [0u8; 256];
    sender
        .send(sent.nodes(), features, ESP_NOW_V1, 0, None, &mut buf, |f| frames.push(f.to_vec()))
        .unwrap();
    let mut map = RemoteMap::<N>::new(weights_tag(&model), None);
    let mut guard = ReplayGuard::<4>::new();
    for frame in &frames {
        map.apply(frame, None, &mut guard).unwrap();
    }
    let mut workspace = Box::new(RemoteWorkspace::<N, { 3 * N }>::new());
    let pose = workspace.register(&src, map.nodes(), &classes, &model, &config).unwrap();

    // Same node matches by id (the scale crosses the link as f16, so scores differ in the last
    // bits) and the same pose to within a millimetre and 2·10⁻⁶ per rotation entry.
    let remote_ids: Vec<u16> = map.complete().map(|n| n.id).collect();
    let own = workspace.own().graph().nodes();
    assert_eq!(own, local.graphs()[0].nodes());
    let ids = |matches: &[sgreg_core::matching::Match], ref_ids: &dyn Fn(usize) -> u16| {
        let mut v: Vec<(u16, u16)> = matches
            .iter()
            .map(|m| (own[usize::from(m.src)].id, ref_ids(usize::from(m.reference))))
            .collect();
        v.sort_unstable();
        v
    };
    let by_graph = |i: usize| local.graphs()[1].nodes()[i].id;
    let by_message = |i: usize| remote_ids[i];
    assert_eq!(ids(workspace.matches(), &by_message), ids(&both.matches, &by_graph));
    assert_eq!(workspace.inliers().len(), workspace.matches().len());
    let (a, b) = (pose.transform, both.pose.transform);
    assert!((a.translation.vector - b.translation.vector).norm() < 1e-3);
    // Rotation matrices entry by entry (angle_to's acos cannot resolve f32 rotations finer than
    // ≈ 5e-4 rad).
    let rotation_gap = (a.rotation.matrix() - b.rotation.matrix()).abs().max();
    assert!(rotation_gap < 2e-6, "{rotation_gap}");
    assert_eq!(pose.inlier_count, both.pose.inlier_count);
}
