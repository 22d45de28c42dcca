// Undo/redo over snapshots of the edited object, and whether it differs from the file.

export class History<T> {
  private states: T[];
  private index = 0;
  private savedIndex = 0;

  constructor(initial: T, private readonly limit = 200) {
    this.states = [structuredClone(initial)];
  }

  get current(): T {
    return structuredClone(this.states[this.index]);
  }

  /** Record a new state (drops the redo branch). Equal to the current one: ignored. */
  push(state: T): void {
    if (JSON.stringify(state) === JSON.stringify(this.states[this.index])) return;
    this.states = this.states.slice(0, this.index + 1);
    this.states.push(structuredClone(state));
    this.index += 1;
    if (this.states.length > this.limit) {
      this.states.shift();
      this.index -= 1;
      this.savedIndex -= 1;
    }
  }

  get canUndo(): boolean {
    return this.index > 0;
  }

  get canRedo(): boolean {
    return this.index < this.states.length - 1;
  }

  undo(): T {
    if (this.canUndo) this.index -= 1;
    return this.current;
  }

  redo(): T {
    if (this.canRedo) this.index += 1;
    return this.current;
  }

  /** The current state is what the file holds. */
  markSaved(): void {
    this.savedIndex = this.index;
  }

  get dirty(): boolean {
    return this.index !== this.savedIndex;
  }
}
