// The JSON the server sends (handhold.server.convert: the smart object dataclasses with
// their snake_case field names, SI units).

export type Vec3 = [number, number, number];
export type Quat = [number, number, number, number];
export type ValueOrRange = number | [number, number];

export interface NodeJson {
  name: string;
  parent: string | null;
  position: Vec3;
  rotation: Quat;
  faces: [number, number][];
}

export interface ParamSetJson {
  name: string;
  hands: ("left" | "right")[];
  wrist_position: ValueOrRange;
  wrist_roll_rad: ValueOrRange;
  wrist_tilt_rad: ValueOrRange;
  spread_rad: ValueOrRange;
  touch_tolerance_m: number;
  thumb: "closed" | "side";
  fingers: "auto" | string[];
  max_postures: number;
  seed: number;
  depth: ValueOrRange | null;
  grasp_type: "auto" | "power" | "hook" | "pinch";
}

export interface RegionJson {
  name: string;
  tube: number;
  sections: [number, number];
  params: ParamSetJson[];
  node: string | null;
  activities: string[];
}

export type MotionJson =
  | { type: "rotate"; axis: Vec3; angle_rad: number }
  | { type: "translate"; axis: Vec3; distance_m: number }
  | { type: "keyframes"; keys: { time_s: number; position: Vec3; rotation: Quat }[] };

export interface AnimationJson {
  name: string;
  node: string;
  duration_s: number;
  motion: MotionJson;
}

export interface HandTargetJson {
  name: string;
  hand: "left" | "right";
  position: Vec3;
  rotation: Quat;
  node: string | null;
  region: string | null;
  params: string | null;
}

export interface SlotJson {
  name: string;
  positions: string[];
  hand_targets: string[];
  activities: string[];
}

export interface RemapJson {
  name: string;
  old_tube: number;
  old_sections: [number, number];
  tube: number | null;
  sections: [number, number] | null;
  overlap: number;
  message: string;
}

export interface SmartObjectJson {
  name: string;
  geometry: { mesh: string; unit: string; up: string };
  features: { n_vertices: number; n_faces: number; diagonal_m: number; radii_m: number[]; tubes: unknown[] };
  description: string | null;
  nodes: NodeJson[];
  grasp_regions: RegionJson[];
  positions: { name: string; position: Vec3; facing: Vec3; node: string | null }[];
  hand_targets: HandTargetJson[];
  animations: AnimationJson[];
  properties: { name: string; value: unknown; type: string | null; unit: string | null }[];
  slots: SlotJson[];
  behaviours: { name: string; script: string; activity: string | null }[];
}

export interface SectionJson {
  index: number;
  centre: Vec3;
  radius_m: number;
  points: number[];
}

export interface TubeJson {
  id: number;
  kind: string;
  colour: string;
  average_radius_m: number;
  length_m: number;
  scale_radius_m: number;
  ends: { stop: string; touches: string; touches_id: number }[];
  sections: SectionJson[];
}

export interface SessionJson {
  mode: "design" | "view";
  target: string;
  object: SmartObjectJson | null;
  has_mesh: boolean;
  tubes: TubeJson[];
  body_colour: string;
  radii_m: number[];
  hand_presets: Record<string, [number, number]>;
  default_param_set: ParamSetJson;
  files: string[];
}

export interface PreviewJson {
  success: boolean;
  reason: string | null;
  grasp_type: string;
  touching: string[];
  region_contacts: string[];
  score: number | null;
  postures_tried: number;
  search_ms: number;
  hand: { length_m: number; breadth_m: number; side: string };
  capsule_states: string[];
  skin_matrices?: number[];
}

export interface HandJson {
  vertices: string;
  faces: string;
  joints: string;
  weights: string;
  colour_group: string;
  n_vertices: number;
  capsules: string[];
  rgb: { skin: string; touching: string; inside: string };
}

export interface Problem {
  message: string;
  line: number;
  column: number;
}
