//! An evaluation's outcome is a function of its job alone, never of what
//! the evaluating thread or evaluator did before: that is what makes the
//! plan the same for every thread and worker count, since which thread
//! gets which job depends on timing.

use std::path::Path;
use std::sync::Arc;

use filament::motion::{ExtrusionPlanner, RobotSpec, TransitSettings};
use filament::problem::{read_problem_file, PrintedSet, Problem};
use filament::search::{plan_evaluator, Direction, Evaluator, Job, Outcome};
use filament::stiffness::StiffnessModel;

/// A REGRESSION job on tre_foil_knot_S1.5 (element 257 with these 66 bars
/// standing) whose self-pair tests skim contact: while the first GJK of
/// each pair was started from the axis kept by the previous query on that
/// thread, a fresh thread found it blocked and the same thread, asked
/// again, extruded it, so two runs with `--threads 2` planned differently.
const STANDING: [usize; 66] = [
    3, 12, 18, 21, 27, 28, 30, 31, 39, 40, 42, 54, 56, 57, 58, 64, 70, 72, 73, 74, 80, 89, 91, 93,
    101, 106, 108, 128, 142, 154, 161, 175, 184, 185, 186, 195, 199, 200, 203, 210, 216, 217, 220,
    228, 234, 235, 237, 239, 242, 248, 253, 254, 264, 265, 271, 272, 275, 276, 277, 278, 279, 280,
    281, 282, 283, 284,
];

/// A catalogue structure (None, and a note, where ../shared is absent),
/// the planner for it and its stiffness model. The robot is the default
/// robot as it was when these jobs were found (`tests/data/
/// kr6_r900_fixed_kdops`: the reference meshes enclosed by K-DOPs of fixed
/// directions only, 39 bodies): which jobs skim contact depends on the
/// geometry to the micrometre, and these are the ones that were seen to
/// plan differently with another thread's history.
fn load(name: &str) -> Option<(Problem, ExtrusionPlanner, Arc<StiffnessModel>)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/problems/extrusion")
        .join(name);
    if !path.exists() {
        eprintln!("skipping: {} not present", path.display());
        return None;
    }
    let problem = read_problem_file(&path).unwrap();
    let robot = RobotSpec {
        urdf: Some(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/kr6_r900_fixed_kdops/kr6_r900_fixed_kdops.urdf"),
        ),
        ..RobotSpec::default()
    };
    let planner = robot.extrusion_planner(&problem).unwrap();
    let model = Arc::new(StiffnessModel::new(&problem));
    Some((problem, planner, model))
}

/// `jobs` evaluated in order on a thread of its own (fresh thread-local
/// state) by an evaluator of its own.
fn on_a_fresh_thread(
    problem: &Problem,
    model: &Arc<StiffnessModel>,
    planner: &ExtrusionPlanner,
    jobs: &[&Job],
) -> Vec<Outcome> {
    std::thread::scope(|s| {
        s.spawn(|| {
            let mut ev = plan_evaluator(
                problem,
                model.clone(),
                planner,
                1.5e-3,
                TransitSettings::default(),
                0,
            );
            jobs.iter().map(|j| ev.evaluate(j)).collect()
        })
        .join()
        .unwrap()
    })
}

#[test]
fn an_outcome_does_not_depend_on_what_the_thread_evaluated_before() {
    let Some((problem, planner, model)) = load("tre_foil_knot_S1.5.json") else {
        return;
    };
    let mut printed_before = PrintedSet::empty(problem.elements.len());
    STANDING.iter().for_each(|&e| {
        printed_before.insert(e);
    });
    let job = Job {
        element: 257,
        attempt: 0,
        direction: Direction::Regression,
        printed_before,
        robot_at: None,
        forward_check: false,
    };
    // Each evaluation sequence on a thread of its own (fresh thread-local
    // state) with an evaluator of its own.
    let on_a_new_thread =
        |times: usize| on_a_fresh_thread(&problem, &model, &planner, &vec![&job; times]);
    let twice = on_a_new_thread(2);
    let once = on_a_new_thread(1);
    let describe = |o: &Outcome| match o {
        Outcome::Extruded(x) => format!("extruded {:?}", x.directed),
        other => format!("{other:?}"),
    };
    assert!(
        twice[0] == twice[1],
        "the same thread answered {} and then {}",
        describe(&twice[0]),
        describe(&twice[1])
    );
    assert!(twice[0] == once[0], "two fresh threads disagree");
}

/// DJMM_bridge's last 684 elements in a plan's print order, from
/// element 3826 on (REGRESSION decides them first).
const BRIDGE_LAST: [usize; 684] = [
    3826, 3754, 3753, 3614, 3613, 6291, 6290, 6083, 6081, 5872, 5740, 5574, 5442, 5276, 5144, 4978,
    4846, 4506, 4507, 4504, 4046, 4505, 4263, 4262, 4050, 4264, 4049, 4051, 4041, 3837, 4499, 3838,
    4254, 3836, 3624, 3832, 3831, 3625, 4696, 4691, 4698, 4704, 4690, 4383, 4382, 4379, 4170, 4169,
    3961, 4166, 5330, 3957, 3953, 4389, 3956, 3744, 3958, 3740, 6373, 6021, 5925, 5031, 4808, 4807,
    4707, 4706, 4491, 4489, 4176, 3963, 3828, 3750, 3615, 4695, 4503, 3743, 3623, 6358, 6028, 5915,
    5705, 5617, 5407, 5319, 5109, 5021, 4811, 6289, 6287, 6102, 6101, 5871, 5752, 5573, 5454, 5275,
    5156, 4977, 4858, 4699, 4697, 4498, 4384, 4259, 4171, 3833, 3745, 3620, 6302, 6082, 5879, 5739,
    5581, 5441, 5283, 5143, 4985, 4845, 6372, 6370, 6008, 6007, 5924, 5692, 5626, 5394, 5328, 5096,
    5030, 4798, 6272, 6271, 6108, 6106, 5860, 5756, 5562, 5458, 5264, 5160, 4966, 4862, 4705, 4703,
    4497, 4496, 4495, 4388, 4387, 4258, 4257, 4175, 4174, 4045, 4044, 3962, 3749, 3748, 3619, 3618,
    6366, 6365, 6025, 6023, 5920, 5703, 5622, 5405, 5324, 5107, 5026, 4809, 6303, 6301, 6071, 6070,
    5880, 5732, 5582, 5434, 5284, 5136, 4986, 4838, 6298, 6297, 6296, 6100, 6099, 6098, 5877, 5876,
    5751, 5750, 5579, 5578, 5453, 5452, 5281, 5280, 5155, 5154, 4983, 4982, 4857, 4856, 6347, 6345,
    6027, 6026, 5908, 5704, 5610, 5406, 5312, 5108, 5014, 4810, 6283, 6107, 5867, 5755, 5569, 5457,
    5271, 5159, 4973, 4861, 6314, 6072, 5887, 5733, 5589, 5435, 5291, 5137, 4993, 4839, 6371, 6019,
    5923, 5699, 5625, 5401, 5327, 5103, 5029, 4805, 6300, 6308, 6299, 6091, 6089, 5878, 5745, 5580,
    5744, 5743, 5447, 5883, 5288, 5287, 5282, 5149, 5586, 4984, 6090, 6088, 5445, 4851, 6346, 6038,
    5907, 5711, 5609, 5413, 5311, 5115, 5013, 4817, 6313, 6312, 6061, 6059, 5886, 5726, 5588, 5428,
    5290, 5130, 4992, 4832, 6284, 6282, 6096, 6095, 5868, 5748, 5570, 5450, 5272, 5152, 4974, 4854,
    6364, 6363, 6362, 6034, 6033, 6032, 5919, 5918, 5709, 5708, 5621, 5620, 5411, 5410, 5323, 5322,
    5113, 5112, 5025, 5024, 4815, 4814, 6335, 6334, 6039, 6037, 5900, 5712, 5602, 5414, 5304, 5116,
    5006, 4818, 6310, 6307, 6087, 5884, 5585, 5446, 5148, 5147, 4990, 4989, 4850, 4849, 6324, 6060,
    5893, 5725, 5595, 5427, 5297, 5129, 4999, 4831, 6325, 6323, 6049, 6048, 5894, 5718, 5596, 5420,
    5298, 5122, 5000, 4824, 6336, 6050, 5901, 5719, 5603, 5421, 5305, 5123, 5007, 4825, 6295, 6097,
    5875, 5749, 5577, 5451, 5279, 5153, 4981, 4855, 6360, 6359, 6020, 6018, 5916, 5700, 5618, 5402,
    5320, 5104, 5022, 4806, 6311, 6309, 6080, 6079, 5885, 5738, 5587, 5440, 5289, 5142, 4991, 4844,
    6355, 6354, 6353, 6036, 6035, 5913, 5710, 5615, 5715, 5412, 5912, 5911, 5317, 5114, 5614, 5316,
    5315, 5019, 5140, 6044, 5418, 4816, 6294, 6293, 6086, 6084, 5874, 5742, 5576, 5444, 5278, 5146,
    4980, 4848, 6078, 6077, 6076, 5737, 5736, 5439, 5438, 5141, 4843, 4842, 6320, 6319, 6318, 5891,
    5890, 5593, 5592, 5295, 5294, 4997, 4996, 6352, 6351, 6046, 6043, 5716, 5613, 5417, 5120, 5119,
    5018, 5017, 4822, 4821, 6361, 6031, 5917, 5707, 5619, 5409, 5321, 5111, 5023, 4813, 6332, 6330,
    5899, 6322, 5898, 5897, 5892, 5600, 5599, 5594, 5904, 6321, 6066, 6069, 6068, 6067, 5730, 5729,
    5731, 5432, 5431, 5302, 5433, 5301, 5606, 5296, 5134, 6055, 5135, 5004, 6342, 4998, 5133, 5126,
    4837, 6305, 6085, 5881, 5741, 5583, 5443, 5285, 5145, 4987, 4847, 6344, 6343, 6047, 6045, 5906,
    5717, 5608, 5419, 5310, 5121, 5012, 4823, 6329, 6065, 5003, 4836, 4835, 6333, 6331, 6058, 6057,
    5724, 5601, 5426, 5303, 5128, 5005, 4830, 6341, 6340, 6056, 6054, 5905, 5723, 5722, 5607, 5425,
    5424, 5309, 5308, 5127, 5011, 5010, 4829, 4828, 6074, 6073, 5734, 5436, 5138, 4840, 6306, 6304,
    5882, 5584, 5286, 4988, 6350, 6348, 6030, 6029, 5910, 5706, 5612, 5408, 5314, 5110, 5016, 4812,
    6075, 5735, 5437, 5139, 4841, 6317, 5889, 5591, 5293, 4995, 6349, 6041, 5909, 5713, 5611, 5415,
    5313, 5117, 5015, 4819, 6064, 6062, 5728, 5430, 5132, 4834, 6316, 6315, 5888, 5590, 5292, 4994,
    6338, 6337, 6042, 6040, 5902, 5714, 5604, 5416, 5306, 5118, 5008, 4820, 6327, 6063, 5895, 5727,
    5597, 5429, 5299, 5131, 5001, 4833, 6328, 6326, 6052, 6051, 5896, 5720, 5598, 5422, 5300, 5124,
    5002, 4826, 6339, 6053, 5903, 5721, 5605, 5423, 5307, 5125, 5009, 4827,
];

/// DJMM_bridge, REGRESSION: element 3826 with everything before it in
/// [`BRIDGE_LAST`] standing, evaluated on a fresh thread and right after
/// the job before it in the search (element 3754, one more bar standing).
/// While the separating axes kept by 3754's proofs carried over, 3826's
/// proofs took other budgets from them, measured elsewhere and found
/// another tool orientation (12 approach waypoints instead of 11), so the
/// bridge planned differently with 1 and 2 threads.
#[test]
fn hints_of_the_job_before_do_not_change_an_outcome() {
    let Some((problem, planner, model)) = load("DJMM_bridge.json") else {
        return;
    };
    let job = |k: usize| {
        let mut printed_before = PrintedSet::full(problem.elements.len());
        BRIDGE_LAST[k..].iter().for_each(|&e| {
            printed_before.remove(e);
        });
        Job {
            element: BRIDGE_LAST[k],
            attempt: 0,
            direction: Direction::Regression,
            printed_before,
            robot_at: None,
            forward_check: false,
        }
    };
    let (before, target) = (job(1), job(0));
    let evaluate = |jobs: &[&Job]| -> Outcome {
        on_a_fresh_thread(&problem, &model, &planner, jobs)
            .pop()
            .unwrap()
    };
    let fresh = evaluate(&[&target]);
    assert!(matches!(fresh, Outcome::Extruded(_)), "{fresh:?}");
    assert!(
        evaluate(&[&before, &target]) == fresh,
        "element 3826's outcome depends on the job evaluated before it"
    );
}
