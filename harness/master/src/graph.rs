//! The coupling graph: direct dependencies, algebraic loops (strongly
//! connected components of the variable graph) and the Gauss-Seidel order.

use crate::loops::AlgebraicLoop;
use harness_system::scenario::Scenario;
use model_description::BaseType;
use model_description::Causality;
use std::collections::HashMap;

/// The loop instance `i` is in (before `Node::in_loop` is set).
pub(crate) fn loops_of(loops: &[AlgebraicLoop], i: usize) -> Option<usize> {
    loops.iter().position(|l| l.members.contains(&i))
}

/// Outputs of an instance that depend directly on each of its inputs, from
/// ModelStructure/Outputs (no `dependencies` attribute: on every input).
fn direct_dependencies(fmu: &harness_host::fmu::Described) -> HashMap<u32, Vec<u32>> {
    let md = &fmu.description;
    let vars = &md.model_variables.variables;
    let inputs: Vec<u32> = vars.iter().filter(|v| v.causality == Causality::Input).map(|v| v.value_reference).collect();
    let mut out = HashMap::new();
    if let Some(outputs) = &md.model_structure.outputs {
        for u in &outputs.unknowns {
            let Some(ov) = md.variable_at(u.index) else { continue };
            let deps: Vec<u32> = match &u.dependencies {
                None => inputs.clone(),
                Some(list) => list
                    .iter()
                    .filter_map(|&i| md.variable_at(i))
                    .filter(|v| v.causality == Causality::Input)
                    .map(|v| v.value_reference)
                    .collect(),
            };
            out.insert(ov.value_reference, deps);
        }
    }
    out
}

/// The coupling graph of a scenario, built once: each instance's direct
/// dependencies, the algebraic loops and the Gauss-Seidel order.
pub(crate) struct CouplingGraph {
    /// Per instance: output vr -> the input vrs it depends on directly.
    pub(crate) dependencies: Vec<HashMap<u32, Vec<u32>>>,
    /// See [`algebraic_loops`].
    pub(crate) loops: Vec<(String, Vec<usize>)>,
    /// See [`gauss_seidel_order`].
    pub(crate) gauss_seidel: Vec<usize>,
}

impl CouplingGraph {
    pub(crate) fn of(s: &Scenario) -> CouplingGraph {
        let dependencies: Vec<HashMap<u32, Vec<u32>>> =
            s.instances.iter().map(|i| direct_dependencies(&i.fmu)).collect();
        let loops = loops_of_graph(s, &dependencies);
        let gauss_seidel = gauss_seidel_order(s, &dependencies);
        CouplingGraph { dependencies, loops, gauss_seidel }
    }
}

/// Names an algebraic loop if the connections and the direct dependencies close one.
pub fn find_algebraic_loop(s: &Scenario) -> Option<String> {
    algebraic_loops(s).into_iter().next().map(|(name, _)| name)
}

/// Every algebraic loop: a name (one cycle through it, per strongly connected
/// component of the variable graph; `; ` between components solved together)
/// and its instances, sorted. Components that share an instance are merged.
pub fn algebraic_loops(s: &Scenario) -> Vec<(String, Vec<usize>)> {
    CouplingGraph::of(s).loops
}

fn loops_of_graph(s: &Scenario, deps: &[HashMap<u32, Vec<u32>>]) -> Vec<(String, Vec<usize>)> {
    // Variable-level graph: output -> input (connection), input -> output (direct dependency).
    let name_of = |inst: usize, vr: u32, causality: Causality| -> String {
        let md = &s.instances[inst].fmu.description;
        let v =
            md.model_variables.variables.iter().find(|v| {
                v.value_reference == vr && v.causality == causality && v.kind.base_type() != BaseType::String
            });
        format!("{}.{}", s.instances[inst].name, v.map_or("?", |v| v.name.as_str()))
    };
    // Nodes: (instance, vr, is_output).
    type V = (usize, u32, bool);
    let mut edges: HashMap<V, Vec<V>> = HashMap::new();
    for c in &s.connections {
        edges.entry((c.from.instance, c.from.vr, true)).or_default().push((c.to.instance, c.to.vr, false));
        for (out_vr, ins) in &deps[c.to.instance] {
            if ins.contains(&c.to.vr) {
                edges.entry((c.to.instance, c.to.vr, false)).or_default().push((c.to.instance, *out_vr, true));
            }
        }
    }
    let mut nodes: Vec<V> = edges.keys().copied().chain(edges.values().flatten().copied()).collect();
    nodes.sort();
    nodes.dedup();
    for list in edges.values_mut() {
        list.sort();
        list.dedup();
    }
    let index: HashMap<V, usize> = nodes.iter().enumerate().map(|(k, &v)| (v, k)).collect();
    let adj: Vec<Vec<usize>> =
        nodes.iter().map(|v| edges.get(v).map_or(Vec::new(), |l| l.iter().map(|w| index[w]).collect())).collect();
    let sccs = strongly_connected(&adj);
    // Components with a cycle (no self-edges exist: a connection joins two instances).
    let mut found: Vec<(String, Vec<usize>)> = Vec::new();
    for comp in sccs.into_iter().filter(|c| c.len() > 1) {
        let inside: std::collections::HashSet<usize> = comp.iter().copied().collect();
        let start = *comp.iter().min().unwrap();
        // Shortest cycle through `start` inside the component (breadth first).
        let mut parent: HashMap<usize, usize> = HashMap::new();
        let mut queue = std::collections::VecDeque::from([start]);
        let mut last = None;
        'bfs: while let Some(v) = queue.pop_front() {
            for &w in &adj[v] {
                if !inside.contains(&w) {
                    continue;
                }
                if w == start {
                    last = Some(v);
                    break 'bfs;
                }
                if let std::collections::hash_map::Entry::Vacant(e) = parent.entry(w) {
                    e.insert(v);
                    queue.push_back(w);
                }
            }
        }
        let mut path = vec![start];
        let mut v = last.expect("a strongly connected component of two or more nodes has a cycle");
        while v != start {
            path.push(v);
            v = parent[&v];
        }
        path[1..].reverse();
        path.push(start);
        let name = path
            .iter()
            .map(|&k| {
                let (i, vr, out) = nodes[k];
                name_of(i, vr, if out { Causality::Output } else { Causality::Input })
            })
            .collect::<Vec<_>>()
            .join(" -> ");
        let mut insts: Vec<usize> = comp.iter().map(|&k| nodes[k].0).collect();
        insts.sort();
        insts.dedup();
        // Merge with the loops found so far that share an instance.
        let mut merged = (name, insts);
        let mut k = 0;
        while k < found.len() {
            if found[k].1.iter().any(|i| merged.1.contains(i)) {
                let (n, is) = found.remove(k);
                merged.0 = format!("{n}; {}", merged.0);
                merged.1.extend(is);
                merged.1.sort();
                merged.1.dedup();
            } else {
                k += 1;
            }
        }
        found.push(merged);
    }
    found.sort_by(|a, b| a.1.cmp(&b.1));
    found
}

/// The strongly connected components of a graph given by adjacency lists
/// (petgraph's Tarjan), in reverse topological order. The edges go into the
/// graph so that each node's neighbours are visited in the lists' order
/// (petgraph walks them from the last added), which fixes the order of the
/// components that no edge orders.
pub(crate) fn strongly_connected(adj: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut graph = petgraph::graph::DiGraph::<(), ()>::with_capacity(adj.len(), adj.iter().map(Vec::len).sum());
    let nodes: Vec<_> = (0..adj.len()).map(|_| graph.add_node(())).collect();
    for (v, targets) in adj.iter().enumerate() {
        for &w in targets.iter().rev() {
            graph.add_edge(nodes[v], nodes[w], ());
        }
    }
    petgraph::algo::tarjan_scc(&graph).into_iter().map(|c| c.into_iter().map(|n| n.index()).collect()).collect()
}

/// Gauss-Seidel order: instances in topological order of the connections;
/// inside a cycle (coupled through states, not algebraically), those whose
/// outputs to the others have no direct feedthrough step first, since they can
/// produce t+h outputs without t+h inputs.
fn gauss_seidel_order(s: &Scenario, deps: &[HashMap<u32, Vec<u32>>]) -> Vec<usize> {
    let n = s.instances.len();
    let mut adj = vec![Vec::new(); n];
    for c in &s.connections {
        if !adj[c.from.instance].contains(&c.to.instance) {
            adj[c.from.instance].push(c.to.instance);
        }
    }
    // Components come in reverse topological order.
    let mut order = Vec::new();
    for comp in strongly_connected(&adj).into_iter().rev() {
        // Within a component: feedthrough-free producers first, then declaration order.
        let has_feedthrough = |i: usize| {
            s.connections
                .iter()
                .filter(|c| c.from.instance == i && comp.contains(&c.to.instance))
                .any(|c| deps[i].get(&c.from.vr).is_some_and(|d| !d.is_empty()))
        };
        let mut keyed: Vec<(bool, usize)> = comp.iter().map(|&i| (has_feedthrough(i), i)).collect();
        keyed.sort_unstable();
        order.extend(keyed.into_iter().map(|(_, i)| i));
    }
    order
}
